//! Records the build's git revision for benchmark and report metadata, and
//! gives the binary an RPATH to the libtorch that torch-sys linked (the pip
//! torch wheel), so it runs without LD_LIBRARY_PATH, and generates the OSMesa bindings of `src/render/context.rs` from Debian's
//! `GL/osmesa.h` (libosmesa6-dev): only `OSMesa*` functions and `OSMESA_*`
//! constants, as a struct of function pointers filled by `dlopen` at run time
//! (bindgen's dynamic-library mode), so a machine without libOSMesa still runs
//! every other command and `render` gets a typed error instead of a loader abort.
use std::path::PathBuf;
use std::process::Command;

/// The OSMesa functions the renderer calls; nothing else is bound.
const OSMESA_FUNCTIONS: &str =
    "OSMesaCreateContextAttribs|OSMesaDestroyContext|OSMesaMakeCurrent|OSMesaGetProcAddress|OSMesaGetCurrentContext";

fn main() {
    let rev = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=BELTGRASP_GIT_REV={rev}");
    println!("cargo:rerun-if-changed=.git/HEAD");
    // HEAD names a branch; its ref file is what changes on a commit.
    if let Ok(head) = std::fs::read_to_string(".git/HEAD") {
        if let Some(r) = head.strip_prefix("ref: ") {
            println!("cargo:rerun-if-changed=.git/{}", r.trim());
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        // libtorch_cuda (and the CUDA libraries it pulls in) only on request:
        // linked, it costs every command ~0.5 s and ~400 MB of resident
        // memory at start-up on a machine without a GPU. With
        // BELTGRASP_LINK_CUDA=1 at build time a GPU can be seen.
        println!("cargo:rerun-if-env-changed=BELTGRASP_LINK_CUDA");
        let cuda = std::env::var("BELTGRASP_LINK_CUDA").is_ok_and(|v| v == "1");
        if cuda && std::path::Path::new(&lib).join("libtorch_cuda.so").exists() {
            println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
        }
    }

    osmesa_bindings();
}

fn osmesa_bindings() {
    let header = ["/usr/include/GL/osmesa.h"].into_iter().map(PathBuf::from).find(|p| p.is_file());
    let Some(header) = header else {
        println!("cargo:warning=GL/osmesa.h not found: install Debian's libosmesa6-dev (tools/setup.sh does it)");
        panic!("GL/osmesa.h not found: apt-get install libosmesa6-dev");
    };
    println!("cargo:rerun-if-changed={}", header.display());
    let bindings = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .allowlist_function(OSMESA_FUNCTIONS)
        .allowlist_var("OSMESA_.*")
        .dynamic_library_name("OsMesaLib")
        .dynamic_link_require_all(true)
        .layout_tests(false)
        .generate()
        .expect("bindgen failed on GL/osmesa.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join("osmesa.rs");
    bindings.write_to_file(out).expect("cannot write osmesa.rs");
}
