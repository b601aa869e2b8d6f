// stb_image_write + stb_image_resize implementations, compiled once for dinemo::io. They encode and
// resample pixels that are already in memory and parse no file, so they stay out of the sanitized
// readers (cmake/DinemoSanitize.cmake), where PNG compression would cost most of a test's time.
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_image_write.h>
#define STB_IMAGE_RESIZE_IMPLEMENTATION
#include <stb_image_resize.h>
