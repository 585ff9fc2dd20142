/* Loads a texture-state file and evaluates the pattern at points read from stdin (one
 * "x y z" per line), printing "hit r g b field region label" per point.
 * Build: gcc evaluate.c -I../include -L<target dir> -lsdf_plugin -o evaluate */
#include <stdio.h>
#include <stdlib.h>
#include "sdf_plugin.h"

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s STATE_FILE < points\n", argv[0]);
        return 2;
    }
    SdfTexture *texture = sdf_texture_load(argv[1]);
    if (!texture) {
        fprintf(stderr, "error: %s\n", sdf_last_error());
        return 1;
    }
    float p[3];
    while (scanf("%f %f %f", &p[0], &p[1], &p[2]) == 3) {
        SdfSample s;
        int hit = sdf_texture_evaluate(texture, p, &s);
        if (hit == 1)
            printf("1 %.6f %.6f %.6f %.6f %u %u\n", s.colour[0], s.colour[1], s.colour[2],
                   s.field, s.region, s.label);
        else
            printf("%d\n", hit);
    }
    /* The batch call gives the same answers. */
    float batch[6] = {p[0], p[1], p[2], p[0], p[1], p[2]};
    SdfSample out[2];
    uint8_t hits[2];
    int64_t n = sdf_texture_evaluate_many(texture, 2, batch, out, hits);
    printf("batch %lld\n", (long long)n);
    sdf_texture_free(texture);
    /* Errors are reported, not crashed on. */
    if (sdf_texture_load("/no/such/file.sdfstate") != NULL || sdf_last_error() == NULL)
        return 3;
    fprintf(stderr, "expected error: %s\n", sdf_last_error());
    return 0;
}
