/* Loads a texture-state file and evaluates the pattern at points read from stdin (one
 * "x y z" per line), printing "hit r g b field region label height roughness metallic" per
 * point. With a model file as second argument (the baked model, or any OBJ/glTF), it then
 * reads lines "triangle b1 b2" and evaluates by triangle the same way.
 *
 * Build (from the repository root; the link gives the library the name its SONAME asks for):
 *   cargo build --release -p sdf-plugin
 *   ln -sf libsdf_plugin.so target/release/libsdf_plugin.so.1
 *   gcc crates/sdf-plugin/examples/evaluate.c -I crates/sdf-plugin/include \
 *       -L target/release -lsdf_plugin -Wl,-rpath,"$PWD/target/release" -o evaluate
 * Run: ./evaluate MODEL.sdfstate [MODEL.glb] < points */
#include <stdio.h>
#include <stdlib.h>
#include "sdf_plugin.h"

static void print_sample(int hit, const SdfSample *s) {
    if (hit == 1)
        printf("1 %.6f %.6f %.6f %.6f %u %u %.6f %.6f %.6f\n", s->colour[0], s->colour[1],
               s->colour[2], s->field, s->region, s->label, s->height, s->roughness,
               s->metallic);
    else
        printf("%d\n", hit);
}

int main(int argc, char **argv) {
    if (argc != 2 && argc != 3) {
        fprintf(stderr, "usage: %s STATE_FILE [MODEL_FILE] < points\n", argv[0]);
        return 2;
    }
    if (sdf_abi_version() != SDF_ABI_VERSION) {
        fprintf(stderr, "error: libsdf_plugin %s has ABI %u, this program was built for %u\n",
                sdf_version(), sdf_abi_version(), SDF_ABI_VERSION);
        return 1;
    }
    fprintf(stderr, "libsdf_plugin %s\n", sdf_version());
    SdfTexture *texture = sdf_texture_load(argv[1]);
    if (!texture) {
        fprintf(stderr, "error: %s\n", sdf_last_error());
        return 1;
    }
    printf("depth %.9g\n", sdf_texture_relief_depth(texture));
    float p[3] = {0, 0, 0};
    /* Points until the first line that is not one ("triangles"). */
    while (scanf("%f %f %f", &p[0], &p[1], &p[2]) == 3) {
        SdfSample s;
        print_sample(sdf_texture_evaluate(texture, p, &s), &s);
    }
    /* The batch call gives the same answers. */
    float batch[6] = {p[0], p[1], p[2], p[0], p[1], p[2]};
    SdfSample out[2];
    uint8_t hits[2];
    int64_t n = sdf_texture_evaluate_many(texture, 2, batch, out, hits);
    printf("batch %lld\n", (long long)n);

    if (argc == 3) {
        SdfMesh *mesh = sdf_mesh_load(texture, argv[2]);
        if (!mesh) {
            fprintf(stderr, "error: %s\n", sdf_last_error());
            return 1;
        }
        /* The mesh keeps the texture alive: it may be freed first. */
        sdf_texture_free(texture);
        texture = NULL;
        printf("mesh %zu %zu %zu\n", sdf_mesh_triangle_count(mesh), sdf_mesh_exact_count(mesh),
               sdf_mesh_primitive_count(mesh));
        char word[32];
        if (scanf("%31s", word) != 1)
            return 4;
        unsigned triangle = 0;
        float b[2] = {0, 0};
        while (scanf("%u %f %f", &triangle, &b[0], &b[1]) == 3) {
            SdfSample s;
            print_sample(sdf_mesh_evaluate(mesh, triangle, b[0], b[1], &s), &s);
        }
        uint32_t tris[2] = {triangle, triangle};
        float bary[4] = {b[0], b[1], b[0], b[1]};
        printf("mesh batch %lld\n",
               (long long)sdf_mesh_evaluate_many(mesh, 2, tris, bary, out, hits));
        sdf_mesh_free(mesh);
    }
    sdf_texture_free(texture);
    /* Errors are reported, not crashed on. */
    if (sdf_texture_load("/no/such/file.sdfstate") != NULL || sdf_last_error() == NULL)
        return 3;
    fprintf(stderr, "expected error: %s\n", sdf_last_error());
    return 0;
}
