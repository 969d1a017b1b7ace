#include "poredry/files.hpp"

#include <sys/stat.h>

#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry {

void require_regular_file(const std::string& path, const char* what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode)) return;
  const char* kind = S_ISDIR(st.st_mode)                        ? "a folder"
                     : S_ISFIFO(st.st_mode)                     ? "a FIFO (named pipe)"
                     : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                     : S_ISSOCK(st.st_mode)                     ? "a socket"
                                                                : "not a regular file";
  throw Error(fmt::format("{}: is {}, not a {}: give the path of the file itself", path, kind, what));
}

}  // namespace poredry
