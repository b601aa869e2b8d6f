// tinygltf + stb_image + stb_image_write + stb_image_resize implementations, compiled once for dinemo::io
// (Debian's tiny_gltf.h includes <nlohmann/json.hpp> and <stb_image.h>).
// Decoded images are capped at 2^16 pixels a side: a corrupt header cannot ask for gigabytes.
#define STBI_MAX_DIMENSIONS (1 << 16)
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_RESIZE_IMPLEMENTATION
#include <stb_image_resize.h>
#define TINYGLTF_IMPLEMENTATION
// dinemo reads geometry only; textures stay on disk.
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
