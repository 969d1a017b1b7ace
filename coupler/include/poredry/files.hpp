#pragma once
// What every stage that reads a file needs before it opens one.
#include <string>

namespace poredry {

// Refuses an input that exists but is not a regular file (a folder, a FIFO, a device: reading
// one would see nothing, block forever or never end), naming what was expected. A missing
// path passes: the reader says so in its own words.
void require_regular_file(const std::string& path, const char* what);

// 64-bit FNV-1a of a file's bytes, as 16 hex digits: a file another program reads blindly
// (a LIGGGHTS restart: a truncated one makes every MPI rank spin) is compared with the
// fingerprint recorded when it was written, before it is handed over.
std::string file_fingerprint(const std::string& path);

}  // namespace poredry
