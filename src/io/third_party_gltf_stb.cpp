// tinygltf + stb_image implementations, compiled once for dinemo::io (Debian's tiny_gltf.h includes
// <nlohmann/json.hpp>, <stb_image.h> and <stb_image_write.h>, whose implementation is in
// third_party_stb_write.cpp).
// Decoded images are capped at 2^16 pixels a side: a corrupt header cannot ask for gigabytes.
#define STBI_MAX_DIMENSIONS (1 << 16)
// PNG and JPEG only: TGA has no signature, so any bytes would decode as one (a 47-byte file as
// tens of millions of pixels), and dinemo reads no other format.
#define STBI_ONLY_PNG
#define STBI_ONLY_JPEG
#define STB_IMAGE_IMPLEMENTATION
#define TINYGLTF_IMPLEMENTATION
// dinemo reads geometry only; textures stay on disk.
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
