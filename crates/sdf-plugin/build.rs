//! Gives the Linux shared library its SONAME, `libsdf_plugin.so.<ABI version>`, so that
//! programs linked against it record the ABI they were built for.

include!("src/abi.rs");

fn main() {
    println!("cargo:rerun-if-changed=src/abi.rs");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libsdf_plugin.so.{SDF_ABI_VERSION}");
    }
}
