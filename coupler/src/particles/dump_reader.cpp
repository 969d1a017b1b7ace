// LIGGGHTS `dump custom` text reader. A snapshot is
//   ITEM: TIMESTEP / n / ITEM: NUMBER OF ATOMS / N / ITEM: BOX BOUNDS ... / 3 lines /
//   ITEM: ATOMS col col ... / N lines
// Every failure names the file and the line, so that a user can open it there.
#include <charconv>
#include <cmath>
#include <fstream>
#include <string_view>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/files.hpp"
#include "poredry/particles.hpp"

namespace poredry {
namespace {

struct FrameStart {
  std::streampos offset;
  long line;  // 1-based line number of "ITEM: TIMESTEP"
};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

class LineReader {
 public:
  LineReader(std::ifstream& in, std::string path, long line) : in_(in), path_(std::move(path)), line_(line - 1) {}

  // Next line, or throws "truncated" with what was expected.
  std::string_view next(const char* expected) {
    if (!std::getline(in_, buf_)) fail(line_ + 1, fmt::format("file ends where {} was expected (truncated snapshot?)", expected));
    ++line_;
    return buf_;
  }
  long line() const { return line_; }

  [[noreturn]] void fail(long line, const std::string& what) const {
    throw Error(fmt::format("{}:{}: {}", path_, line, what));
  }

  double number(std::string_view tok, const char* what) const {
    double v = 0;
    auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (ec != std::errc() || p != tok.data() + tok.size() || !std::isfinite(v))
      fail(line_, fmt::format("{} '{}' is not a finite number", what, tok));
    return v;
  }
  std::int64_t integer(std::string_view tok, const char* what) const {
    std::int64_t v = 0;
    auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (ec != std::errc() || p != tok.data() + tok.size()) {
      // LIGGGHTS may write integral columns as floats ("12.0"): accept exact integers.
      double d = number(tok, what);
      if (d != std::floor(d)) fail(line_, fmt::format("{} '{}' is not an integer", what, tok));
      if (std::abs(d) > 9007199254740992.0)  // 2^53: beyond it a float no longer names one integer
        fail(line_, fmt::format("{} '{}' is out of range", what, tok));
      return static_cast<std::int64_t>(d);
    }
    return v;
  }

 private:
  std::ifstream& in_;
  std::string path_;
  long line_;
  std::string buf_;
};

// Every frame's start. A frame's claimed atom count is checked against the bytes left as soon
// as it is read: an atom line (id x y z radius) takes at least 10 bytes, and a claim the file
// cannot hold would otherwise be found only after the whole file had been indexed (3e8 atoms
// claimed in a 2.4 GB file read to its end first).
std::vector<FrameStart> index_frames(std::ifstream& in, const std::string& path) {
  std::vector<FrameStart> frames;
  std::string buf;
  long line = 0;
  in.seekg(0, std::ios::end);
  const double size = static_cast<double>(in.tellg());
  in.seekg(0);
  bool count_next = false;
  for (;;) {
    std::streampos pos = in.tellg();
    if (!std::getline(in, buf)) break;
    ++line;
    const std::string_view t = trim(buf);
    if (count_next) {
      count_next = false;
      double n = 0;
      const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
      const double left = size - static_cast<double>(in.tellg());
      if (ec == std::errc() && end == t.data() + t.size() && n > 100000 && n * 10.0 > left + 1.0)
        throw Error(fmt::format("{}:{}: the header claims {} atoms, but only {} bytes follow (truncated file, or a "
                                "wrong NUMBER OF ATOMS)",
                                path, line, std::string(t), static_cast<long long>(left)));
    }
    if (t == "ITEM: TIMESTEP") frames.push_back({pos, line});
    count_next = t == "ITEM: NUMBER OF ATOMS";
  }
  in.clear();
  return frames;
}

std::ifstream open_dump(const std::string& path) {
  require_regular_file(path, "dump file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open the dump file (does it exist and is it readable?)", path));
  return in;
}

}  // namespace

int count_dump_frames(const std::string& path) {
  auto in = open_dump(path);
  return static_cast<int>(index_frames(in, path).size());
}

ParticleSet read_dump(const std::string& path, int frame) {
  auto in = open_dump(path);
  auto frames = index_frames(in, path);
  if (frames.empty())
    throw Error(fmt::format("{}:1: no 'ITEM: TIMESTEP' line: empty file or not a LIGGGHTS dump custom file", path));
  int n_frames = static_cast<int>(frames.size());
  int k = frame < 0 ? n_frames + frame : frame;
  if (k < 0 || k >= n_frames)
    throw Error(fmt::format("{}: frame {} requested but the dump has {} snapshot(s) (use 0..{} or -1 for the last)",
                            path, frame, n_frames, n_frames - 1));
  in.seekg(frames[k].offset);
  LineReader rd(in, path, frames[k].line);

  ParticleSet ps;
  rd.next("ITEM: TIMESTEP");
  ps.timestep = rd.integer(trim(rd.next("the timestep")), "timestep");

  auto item = trim(rd.next("ITEM: NUMBER OF ATOMS"));
  if (item != "ITEM: NUMBER OF ATOMS") rd.fail(rd.line(), fmt::format("expected 'ITEM: NUMBER OF ATOMS', found '{}'", item));
  std::int64_t n = rd.integer(trim(rd.next("the number of atoms")), "number of atoms");
  if (n < 0) rd.fail(rd.line(), "negative number of atoms");

  item = trim(rd.next("ITEM: BOX BOUNDS"));
  if (item.rfind("ITEM: BOX BOUNDS", 0) != 0) rd.fail(rd.line(), fmt::format("expected 'ITEM: BOX BOUNDS', found '{}'", item));
  if (item.find("xy") != std::string_view::npos)
    rd.fail(rd.line(), "triclinic box: poredry needs an orthogonal box (dump from a box without tilt)");
  {
    // boundary flags, one per axis (pp, ff, fm, ss ...): the network closes every side of the
    // sample with a wall, which a periodic side is not
    const auto flags = split(item.substr(std::string_view("ITEM: BOX BOUNDS").size()));
    for (std::size_t d = 0; d < flags.size() && d < 3; ++d)
      if (flags[d].find('p') != std::string_view::npos)
        rd.fail(rd.line(), fmt::format("periodic boundary '{}' along {}: poredry closes the sample with a wall on "
                                       "every side and cannot dry a periodic packing; dump a packing made between "
                                       "fixed walls (LIGGGHTS boundary f f f, as poredry pack makes it)",
                                       flags[d], "xyz"[d]));
  }
  for (int d = 0; d < 3; ++d) {
    auto tok = split(rd.next("a box bounds line"));
    if (tok.size() < 2) rd.fail(rd.line(), "box bounds line needs 'lo hi'");
    ps.box_lo[d] = rd.number(tok[0], "box bound");
    ps.box_hi[d] = rd.number(tok[1], "box bound");
    if (!(ps.box_hi[d] > ps.box_lo[d]))
      rd.fail(rd.line(), fmt::format("empty box: {} bound hi {} is not above lo {}", "xyz"[d], ps.box_hi[d], ps.box_lo[d]));
  }

  item = trim(rd.next("ITEM: ATOMS"));
  if (item.rfind("ITEM: ATOMS", 0) != 0) rd.fail(rd.line(), fmt::format("expected 'ITEM: ATOMS ...', found '{}'", item));
  auto header = split(item.substr(std::string_view("ITEM: ATOMS").size()));
  std::unordered_map<std::string, int> col;
  const long header_line = rd.line();
  // A repeated column (the LIGGGHTS packing tutorial dumps `id type type x y z ...`) is
  // harmless unless poredry reads it and the copies differ: those are compared row by row.
  static const std::unordered_set<std::string_view> read_columns = {
      "id", "type", "radius", "diameter", "x", "y", "z", "xu", "yu", "zu", "xs", "ys", "zs"};
  struct Copy {
    int first, repeat;
    std::string name;  // owned: the header line's buffer is reused for the atom lines
  };
  std::vector<Copy> copies;  // of the columns poredry reads
  for (int i = 0; i < static_cast<int>(header.size()); ++i) {
    auto [it, fresh] = col.emplace(std::string(header[i]), i);
    if (!fresh && read_columns.count(header[i])) copies.push_back({it->second, i, std::string(header[i])});
  }
  auto need = [&](std::initializer_list<const char*> names) -> int {
    for (const char* nm : names)
      if (auto it = col.find(nm); it != col.end()) return it->second;
    return -1;
  };
  int c_id = need({"id"});
  int c_type = need({"type"});
  int c_r = need({"radius"});
  int c_d = need({"diameter"});
  if (c_id < 0) rd.fail(header_line, "missing column 'id' in the ATOMS header (add id to the dump custom line)");
  if (c_r < 0 && c_d < 0) rd.fail(header_line, "missing column 'radius' in the ATOMS header (add radius to the dump custom line)");
  int c_x[3];
  bool scaled = false;
  const char* plain[3] = {"x", "y", "z"};
  const char* unwrapped[3] = {"xu", "yu", "zu"};
  const char* scaled_names[3] = {"xs", "ys", "zs"};
  for (int d = 0; d < 3; ++d) {
    c_x[d] = need({plain[d], unwrapped[d]});
    if (c_x[d] < 0) {
      c_x[d] = need({scaled_names[d]});
      if (c_x[d] >= 0) scaled = true;
    }
    if (c_x[d] < 0) rd.fail(header_line, fmt::format("missing column '{}' in the ATOMS header", plain[d]));
  }

  const std::size_t ncol = header.size();
  {
    // the header's count is a claim: an atom line takes at least 2 bytes per column, so a
    // large count the rest of the file cannot hold is refused before anything is allocated
    // for it (a small truncated snapshot is reported at the line where it ends)
    const std::streampos here = in.tellg();
    in.seekg(0, std::ios::end);
    const double left = static_cast<double>(in.tellg() - here);
    in.seekg(here);
    if (n > 100000 && static_cast<double>(n) * 2.0 * static_cast<double>(ncol) > left + 1.0)
      throw Error(fmt::format("{}:{}: the header claims {} atoms, but only {} bytes follow (truncated file, or a "
                              "wrong NUMBER OF ATOMS)",
                              path, header_line - 5, n, static_cast<long long>(left)));
  }
  ps.id.resize(n);
  ps.type.assign(n, 1);
  ps.centre.resize(n);
  ps.radius.resize(n);
  std::unordered_set<std::int64_t> seen;
  seen.reserve(static_cast<std::size_t>(n) * 2);
  for (std::int64_t i = 0; i < n; ++i) {
    auto line = rd.next("an atom line");
    if (trim(line).rfind("ITEM:", 0) == 0)
      rd.fail(rd.line(), fmt::format("truncated snapshot: {} atom lines found, the header says {}", i, n));
    auto tok = split(line);
    if (tok.size() != ncol)
      rd.fail(rd.line(), fmt::format("{} fields, the ATOMS header has {} columns", tok.size(), ncol));
    for (const auto& [first, repeat, name] : copies)
      if (tok[first] != tok[repeat])
        rd.fail(rd.line(), fmt::format("column '{}' appears twice in the ATOMS header and its copies differ ('{}' and "
                                       "'{}'): poredry cannot tell which one to read",
                                       name, tok[first], tok[repeat]));
    ps.id[i] = rd.integer(tok[c_id], "id");
    if (!seen.insert(ps.id[i]).second) rd.fail(rd.line(), fmt::format("duplicate atom id {}", ps.id[i]));
    if (c_type >= 0) {
      const std::int64_t t = rd.integer(tok[c_type], "type");
      if (t < 1 || t > 1000000) rd.fail(rd.line(), fmt::format("atom {} has type {} (types are 1, 2, ...)", ps.id[i], t));
      ps.type[i] = static_cast<int>(t);
    }
    for (int d = 0; d < 3; ++d) {
      double v = rd.number(tok[c_x[d]], "coordinate");
      ps.centre[i][d] = scaled ? ps.box_lo[d] + v * (ps.box_hi[d] - ps.box_lo[d]) : v;
    }
    double r = c_r >= 0 ? rd.number(tok[c_r], "radius") : 0.5 * rd.number(tok[c_d], "diameter");
    if (!(r > 0)) rd.fail(rd.line(), fmt::format("atom {} has radius {} (radii must be positive)", ps.id[i], r));
    ps.radius[i] = r;
  }
  if (n == 0) throw Error(fmt::format("{}:{}: the snapshot has no atoms", path, header_line));
  validate(ps, path);
  return ps;
}

}  // namespace poredry
