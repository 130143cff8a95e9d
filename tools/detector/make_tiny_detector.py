"""Writes tests/fixtures/tiny_detector.torchscript: a TorchScript file in the
layout of an Ultralytics OBB export (extra/config.txt metadata, output
[1, 4 + 5 + 1, N]) but a few kilobytes, the seed the loader fuzzer mutates.
Run once by hand (python3 tools/detector/make_tiny_detector.py); the file is committed."""
import json
import pathlib

import torch


class Tiny(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.conv = torch.nn.Conv2d(3, 10, kernel_size=8, stride=8)

    def forward(self, x):
        return self.conv(x).flatten(2)


meta = {"description": "beltgrasp's loader-fuzzing fixture", "stride": 8, "task": "obb", "batch": 1,
        "imgsz": [32, 32], "names": {"0": "apple", "1": "cuboid", "2": "cylinder", "3": "soda_can_top", "4": "triangular_prism"}}
torch.manual_seed(0)
out = pathlib.Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "tiny_detector.torchscript"
torch.jit.save(torch.jit.script(Tiny().eval()), str(out), _extra_files={"config.txt": json.dumps(meta)})
print(out, out.stat().st_size)
