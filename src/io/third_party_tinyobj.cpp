// tinyobjloader's implementation, compiled here (double precision) so consumers need no library.
#define TINYOBJLOADER_IMPLEMENTATION
#define TINYOBJLOADER_USE_DOUBLE
#include <tiny_obj_loader.h>
