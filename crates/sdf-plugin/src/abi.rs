// Included by build.rs too (for the SONAME), so it holds this one item only.

/// Version of the C ABI: bumped on every change that breaks a program built against an
/// older header (a struct's layout, a function's signature or meaning). The Linux library's
/// SONAME is `libsdf_plugin.so.<SDF_ABI_VERSION>`; compare with `sdf_abi_version()` at run
/// time.
pub const SDF_ABI_VERSION: u32 = 1;
