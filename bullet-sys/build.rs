//! Builds the C++ shim over Debian's libbullet (double precision, through
//! pkg-config `bullet-float64`) and generates bindings for `shim/bs.h` only.

use std::env;
use std::path::PathBuf;

const SHIM_SOURCES: [&str; 5] = ["shim/world.cpp", "shim/shapes.cpp", "shim/bodies.cpp", "shim/multibody.cpp", "shim/queries.cpp"];

fn main() {
    let bullet = match pkg_config::Config::new().cargo_metadata(false).probe("bullet-float64") {
        Ok(lib) => lib,
        Err(err) => {
            println!(
                "cargo:warning=bullet-float64 not found through pkg-config ({err}); \
                 install Debian's libbullet-dev (tools/setup.sh does it)"
            );
            panic!("bullet-float64 not found: apt-get install libbullet-dev");
        }
    };

    let mut build = cc::Build::new();
    build.cpp(true).std("c++17").flag_if_supported("-Wno-unused-parameter");
    build.define("BT_USE_DOUBLE_PRECISION", None);
    for path in &bullet.include_paths {
        build.include(path);
    }
    build.include("shim");
    // BELTGRASP_SANITIZE=address,undefined (tools/ci/sanitize.sh): the shim
    // instrumented with gcc's sanitizers, their runtimes linked.
    println!("cargo:rerun-if-env-changed=BELTGRASP_SANITIZE");
    let sanitize = env::var("BELTGRASP_SANITIZE").unwrap_or_default();
    if !sanitize.is_empty() {
        build.flag(format!("-fsanitize={sanitize}")).flag("-fno-omit-frame-pointer").flag("-fno-sanitize-recover=all").flag("-g");
    }
    for src in SHIM_SOURCES {
        build.file(src);
        println!("cargo:rerun-if-changed={src}");
    }
    println!("cargo:rerun-if-changed=shim/bs.h");
    println!("cargo:rerun-if-changed=shim/internal.hpp");
    build.compile("bullet_shim");

    for path in &bullet.link_paths {
        println!("cargo:rustc-link-search=native={}", path.display());
    }
    for lib in ["BulletDynamics-float64", "BulletCollision-float64", "LinearMath-float64"] {
        println!("cargo:rustc-link-lib=dylib={lib}");
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
    for (name, lib) in [("address", "asan"), ("undefined", "ubsan")] {
        if sanitize.split(',').any(|s| s == name) {
            println!("cargo:rustc-link-lib=dylib={lib}");
        }
    }

    let bindings = bindgen::Builder::default()
        .header("shim/bs.h")
        .allowlist_function("bs_.*")
        .allowlist_type("bs_.*")
        .allowlist_var("BS_.*")
        .derive_default(true)
        .derive_debug(true)
        .derive_copy(true)
        .generate()
        .expect("bindgen failed on shim/bs.h");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap()).join("bindings.rs");
    bindings.write_to_file(out).expect("cannot write bindings.rs");
}
