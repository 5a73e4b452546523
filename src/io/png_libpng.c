/* png_libpng.c: the libpng adapter (png_write.h). The only file that
 * includes <png.h>; it uses libpng's simplified write API. */
#include <errno.h>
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
  errno = 0;
  int ok = png_image_write_to_stdio(&img, f, 0, rgb, 0, NULL);
  if (ok && fflush(f) != 0) ok = 0; /* a full disk may show only when the buffer goes out */
  /* libpng says only "Write Error": the write's own reason (ENOSPC, EIO)
   * is in errno, or in the stream's error state. */
  int e = errno;
  enum pf_status st = PF_OK;
  if (!ok && e != 0)
    st = pf_error_set(err, PF_ERR_IO, path, 0, "cannot write the PNG: %s", strerror(e));
  else if (!ok)
    st = pf_error_set(err, PF_ERR_IO, path, 0, "cannot write the PNG: %s", img.message);
  png_image_free(&img);
  return st;
}
