//! sdf-surface: smooth SDF textures on the surface of triangle meshes.
