/* png_libpng.c: the libpng adapter (png_write.h). The only file that
 * includes <png.h>; it uses libpng's simplified write API. */
#include <string.h>

#include <png.h>

#include "io/png_write.h"

enum pf_status pf_png_write_rgb(FILE *f, const char *path, int width, int height,
                                const unsigned char *rgb, struct pf_error *err) {
  png_image img;
  memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = (png_uint_32)width;
  img.height = (png_uint_32)height;
  img.format = PNG_FORMAT_RGB;
  img.flags = PNG_IMAGE_FLAG_FAST; /* speed over size: a plot, not an archive */
  int ok = png_image_write_to_stdio(&img, f, 0, rgb, 0, NULL);
  enum pf_status st = ok ? PF_OK
                         : pf_error_set(err, PF_ERR_IO, path, 0, "cannot write the PNG: %s",
                                        img.message);
  png_image_free(&img);
  return st;
}
