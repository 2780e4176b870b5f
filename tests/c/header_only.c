/* Compiled by tests/c_header.rs as C99, C11, C++11 and C++17 with -Wall -Wextra -Wpedantic
 * -Werror: the public header must stand alone. Included twice to check the include guard. */
#include "layered.h"
#include "layered.h"
