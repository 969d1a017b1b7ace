#include <fstream>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/io.hpp"

namespace poredry::io {

void write_text_atomic(const std::string& path, const std::string& content) {
  write_atomic(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(fmt::format("{}: cannot create the file (does the folder exist and is it writable?)", tmp));
    out << content;
    out.flush();
    if (!out) throw Error(fmt::format("{}: write failed (disk full?)", tmp));
  });
}

void write_json_atomic(const std::string& path, const nlohmann::json& j) { write_text_atomic(path, j.dump(2) + "\n"); }

}  // namespace poredry::io
