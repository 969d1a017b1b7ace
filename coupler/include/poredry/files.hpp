#pragma once
// What every stage that reads a file needs before it opens one.
#include <string>

namespace poredry {

// Refuses an input that exists but is not a regular file (a folder, a FIFO, a device: reading
// one would see nothing, block forever or never end), naming what was expected. A missing
// path passes: the reader says so in its own words.
void require_regular_file(const std::string& path, const char* what);

}  // namespace poredry
