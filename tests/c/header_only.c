/* Compiled by tests/c_header.rs as C99, C11, C++11 and C++17 with -Wall -Wextra -Wpedantic
 * -Werror: the public header must stand alone. Included twice to check the include guard. */

/* A renderer's own header can name the types without including ours: the structs have tags. */
struct LayeredMaterial;
struct LayeredSample;
struct LayeredShadingPoint;
void renderer_shade(const struct LayeredMaterial *m, const struct LayeredShadingPoint *p,
                    struct LayeredSample *out);

#include "layered.h"
#include "layered.h"

/* The forward declarations name the same types. */
void renderer_shade(const LayeredMaterial *m, const LayeredShadingPoint *p, LayeredSample *out);

/* A zero-initialised LayeredParam is a constant. */
typedef char layered_no_texture_is_zero[LAYERED_NO_TEXTURE == 0 ? 1 : -1];
