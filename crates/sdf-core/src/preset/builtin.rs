//! The presets shipped with the crate, embedded in the binary.

/// `(name, text of presets/NAME.toml)` for every name, so a name is written once.
macro_rules! embedded {
    ($($name:literal),* $(,)?) => {
        &[$(($name, include_str!(concat!("../../presets/", $name, ".toml")))),*]
    };
}

/// The presets compiled into the crate, as `(name, TOML text)`.
pub const BUILTIN: &[(&str, &str)] = embedded![
    "random-binary",
    "blend-radius",
    "offset-grow",
    "spots",
    "stripes",
    "branching",
    "clusters",
    "uniform-points",
    "density-spots",
    "outlined-spots",
    "rounded-spots",
    "smooth-stripes",
    "giraffe",
    "smooth-voronoi",
    "maze",
    "grayscale",
    "cluster-size-map",
    "ring-boundary",
    "leopard",
    "cheetah",
    "zebra",
    "holstein",
    "spotted-frog",
    "poison-dart-frog",
    "pufferfish",
    "clown-triggerfish",
    "angelfish",
    "tortoise-shell",
    "coral-maze",
    "dragonfly-wing",
];
