/*
 * sdf_plugin.h: evaluate smooth SDF textures baked by sdf-bake, from any renderer.
 *
 * sdf-bake writes a texture-state file (MODEL.sdfstate) beside every baked model. Load it
 * once, then evaluate the pattern at world-space points on the model's surface (ray hits),
 * from any number of threads at once: a loaded texture is immutable.
 *
 * Link with -lsdf_plugin (libsdf_plugin.so / .dylib / sdf_plugin.dll, built by
 * `cargo build --release -p sdf-plugin`).
 */
#ifndef SDF_PLUGIN_H
#define SDF_PLUGIN_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* An opaque loaded texture. */
typedef struct SdfTexture SdfTexture;

/* The pattern at one point. */
typedef struct SdfSample {
    float colour[3];  /* linear RGB */
    /* Signed field of the dominant region, in units of sqrt(surface area): < 0 inside
     * it, 0 on its edge. Always finite and within [-L, L], L the widest contour window
     * (a little over the longest edge of the surface graph): it equals dN - K while
     * |dN - K| <= L/2 and then saturates smoothly (C1) toward -L deep inside a region,
     * where no contour window reaches and dN is no distance. */
    float field;
    uint32_t region;  /* dominant region, UINT32_MAX if none */
    uint32_t label;   /* its label, UINT32_MAX if none */
    float weight;     /* sum of blend weights (about 1 where regions tile the surface) */
} SdfSample;

/* Loads a texture-state file. Returns NULL on failure; sdf_last_error() says why. */
SdfTexture *sdf_texture_load(const char *path);

/* Frees a texture from sdf_texture_load (NULL is ignored). */
void sdf_texture_free(SdfTexture *texture);

/* Evaluates the pattern at the surface point closest to `point` (x, y, z, world space).
 * Returns 1 and fills *out; 0 where the surface has no pattern (*out is left untouched);
 * -1 for NULL arguments or a non-finite point. */
int sdf_texture_evaluate(const SdfTexture *texture, const float point[3], SdfSample *out);

/* Evaluates `count` points (xyz triples) into `out`; `hits` (may be NULL) gets 1 or 0 per
 * point as sdf_texture_evaluate returns. Returns the number of points evaluated with a hit,
 * or -1 for NULL arguments. */
int64_t sdf_texture_evaluate_many(const SdfTexture *texture, size_t count, const float *points,
                                  SdfSample *out, uint8_t *hits);

/* Checks that `model` (.obj, .gltf or .glb, read by the tools' own model reader; files it
 * names must lie in its folder) is the model the texture was baked for. Returns 1 if it is,
 * 0 if not (sdf_last_error() says how far off it lies), -1 if it cannot be read. */
int sdf_texture_check_model(const SdfTexture *texture, const char *model);

/* The last error on this thread, or NULL. Valid until the next call on this thread. */
const char *sdf_last_error(void);

#ifdef __cplusplus
}
#endif

#endif /* SDF_PLUGIN_H */
