"""The Gymnasium env: checkers, spaces, seeding, errors, rendering."""
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import beltgrasp
from beltgrasp import ConfigError, EnvError

SHORT = {"env": {"max_steps": 20}}


def trace(env, seed, steps=30):
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        out += [obs, np.array([reward])]
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return np.concatenate(out)


def test_gymnasium_and_sb3_checkers_pass():
    env = gym.make(beltgrasp.ENV_ID, config=SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(beltgrasp.ConveyorGraspEnv(SHORT), warn=True)


def make_in_a_fresh_process(env_id):
    """A new interpreter that makes the env by `env_id` without importing beltgrasp first,
    as a worker process does (RLlib's env runners, SubprocVecEnv, multiprocessing)."""
    code = (
        "import gymnasium as gym\n"
        f"env = gym.make({env_id!r})\n"
        "obs, _ = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print(env.spec.id, obs.shape[0])\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)


def test_a_fresh_process_makes_the_env_by_module_and_id():
    # Gymnasium's "module:id" imports the module first, and importing beltgrasp registers the id.
    out = make_in_a_fresh_process("beltgrasp:" + beltgrasp.ENV_ID)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [beltgrasp.ENV_ID, "15"]
    # The plain id names a namespace no import has registered yet in that process.
    out = make_in_a_fresh_process(beltgrasp.ENV_ID)
    assert out.returncode != 0
    assert "NamespaceNotFound: Namespace beltgrasp not found" in out.stderr, out.stderr


def test_spaces_are_float32_and_follow_the_layout():
    env = gym.make(beltgrasp.ENV_ID)
    assert env.observation_space.shape == (15,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (7,) and env.action_space.dtype == np.float32
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert set(info) == {"seed", "speed_mps", "object"} and info["object"] == "can"
    speed = gym.make(beltgrasp.ENV_ID, config={"env": {"observation": "speed"}, "scene": {"speed_mps": {"min": 0.1, "max": 0.1}}})
    obs, _ = speed.reset(seed=3)
    assert speed.observation_space.shape == (16,)
    assert abs(obs[15] - 0.1) < 1e-6, "the oracle reports the belt's speed"


def test_info_holds_the_typed_step_fields_as_plain_values():
    env = gym.make(beltgrasp.ENV_ID, config=SHORT)
    env.reset(seed=1)
    _, reward, terminated, truncated, info = env.step(np.zeros(7, np.float32))
    assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
    assert info["success"] is False and info["collision"] is None and info["steps"] == 1
    assert info["offset_m"].shape == (3,) and isinstance(info["distance_m"], float)
    assert abs(info["time_s"] - 1 / 60) < 1e-9


def test_gymnasiums_sync_vector_env_batches_a_collision_beside_an_env_without_one():
    # RLlib's env runners and gymnasium.make_vec(vectorization_mode="sync") batch the step
    # infos key by key: a key must not hold a dict in one env and None in another.
    venv = gym.vector.SyncVectorEnv([lambda: beltgrasp.ConveyorGraspEnv() for _ in range(2)])
    venv.reset(seed=0)
    into_belt = np.array([[0, 1, 0, 0, 0, 0, 0], [0] * 7], dtype=np.float32)
    for _ in range(200):
        _, _, terminated, _, info = venv.step(into_belt)
        if terminated[0]:
            break
    assert terminated[0] and not terminated[1]
    # The collision's kind under its key, its robot link beside it (masked where absent).
    assert list(info["collision"]) == ["belt", None]
    assert info["_collision_link"].tolist() == [True, False] and info["collision_link"][0] == 8
    venv.close()


def test_tagged_info_values_flatten_to_their_tag_with_their_fields_beside():
    from beltgrasp._native import _flat_info_of_json as flat

    info = flat('{"collision": null, "pick_place_miss": {"collision": {"kind": "belt", "link": 8}},'
                ' "blowup": {"kind": "joint_too_fast", "joint": 3, "speed_rad_s": 40.0}, "steps": 7}')
    assert info == {
        "collision": None, "pick_place_miss": "collision", "pick_place_miss_collision": "belt",
        "pick_place_miss_collision_link": 8, "blowup": "joint_too_fast", "blowup_joint": 3,
        "blowup_speed_rad_s": 40.0, "steps": 7,
    }
    assert flat('{"pick_place_miss": "not_lifted"}') == {"pick_place_miss": "not_lifted"}
    # A field that would flatten onto an existing key is refused, not overwritten.
    with pytest.raises(EnvError, match="collision_link"):
        flat('{"collision": {"kind": "belt", "link": 8}, "collision_link": 1}')


def test_same_seed_same_episodes_other_seed_other_ones():
    a = trace(gym.make(beltgrasp.ENV_ID, config=SHORT), 7)
    b = trace(gym.make(beltgrasp.ENV_ID, config=SHORT), 7)
    c = trace(gym.make(beltgrasp.ENV_ID, config=SHORT), 8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_config_from_a_toml_file_and_from_a_dict_agree(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[env]\nmax_steps = 20\n\n[scene]\nobjects = ["carton"]\n')
    from_file = gym.make(beltgrasp.ENV_ID, config=str(path))
    from_dict = gym.make(beltgrasp.ENV_ID, config={"env": {"max_steps": 20}, "scene": {"objects": ["carton"]}})
    assert from_file.reset(seed=2)[1]["object"] == "carton"
    assert np.array_equal(trace(from_file, 2), trace(from_dict, 2))


def test_the_fast_physics_profile_is_a_config_field():
    fast = gym.make(beltgrasp.ENV_ID, config={"physics": {"profile": "fast"}, "env": {"max_steps": 20}})
    parity = gym.make(beltgrasp.ENV_ID, config={"env": {"max_steps": 20}})
    # The same episode start; the physics differs (iterations, time step), so the trajectories part.
    assert np.array_equal(fast.reset(seed=3)[0], parity.reset(seed=3)[0])
    assert not np.array_equal(trace(fast, 3), trace(parity, 3))


@pytest.mark.parametrize(
    "config, names",
    [
        ({"env": {"max_steps": 0}}, "max_steps"),
        ({"env": {"no_such_field": 1}}, "no_such_field"),
        ({"scene": {"speed_mps": {"min": -1.0, "max": 0.1}}}, "speed_mps"),
        ({"env": {"observation": "pixels"}}, "pixels"),
        ({"physics": {"dt_s": "fast"}}, "dt_s"),
        ({"physics": {"profile": "quick"}}, "quick"),
        ("/no/such/config.toml", "/no/such/config.toml"),
        (42, "config must be"),
    ],
)
def test_a_bad_config_raises_an_exception_naming_the_field(config, names):
    with pytest.raises(ConfigError, match=names):
        gym.make(beltgrasp.ENV_ID, config=config)


def test_bad_actions_and_misuse_raise_instead_of_crashing():
    env = beltgrasp.ConveyorGraspEnv(SHORT)
    with pytest.raises(EnvError, match="reset"):
        env.step(np.zeros(7, np.float32))
    env.reset(seed=0)
    with pytest.raises(EnvError, match="6 values"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(EnvError, match="not a number"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0, 0], np.float32))
    with pytest.raises(gym.error.Error, match="greater or equal to zero"):
        env.reset(seed=-1)
    with pytest.raises(ValueError):
        beltgrasp.ConveyorGraspEnv(render_mode="human")
    with pytest.raises(EnvError, match="render"):
        env._native.render()


def test_rgb_array_renders_the_camera_frame():
    env = gym.make(beltgrasp.ENV_ID, config={"render": {"width_px": 320, "height_px": 240}}, render_mode="rgb_array")
    env.reset(seed=4)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10, "a scene, not a blank frame"
    env.step(np.ones(7, np.float32))
    assert not np.array_equal(env.render(), frame), "the arm moved"


def test_record_video_writes_an_episode(tmp_path):
    config = {"render": {"width_px": 160, "height_px": 120}, "env": {"max_steps": 12}}
    env = gym.make(beltgrasp.ENV_ID, config=config, render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=1)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(7, np.float32))
        done = terminated or truncated
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    import imageio_ffmpeg

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(videos[0]))
    assert frames >= 12
    reader = imageio_ffmpeg.read_frames(str(videos[0]))
    meta = next(reader)
    assert tuple(meta["size"]) == (160, 120)
