#include "poredry/files.hpp"

#include <sys/stat.h>

#include <cstdint>
#include <fstream>
#include <vector>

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

std::string file_fingerprint(const std::string& path) {
  require_regular_file(path, "file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open the file", path));
  std::uint64_t h = 1469598103934665603ull;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    for (std::streamsize i = 0; i < in.gcount(); ++i) h = (h ^ static_cast<unsigned char>(buf[i])) * 1099511628211ull;
  }
  return fmt::format("{:016x}", h);
}

}  // namespace poredry
