#include "io/mesh_file_check.hpp"

#include <climits>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <system_error>
#include <vector>

#include "blendcore/errors.hpp"

namespace blendcore::detail {
namespace {

constexpr std::uint64_t kMaxVertices = static_cast<std::uint64_t>(std::numeric_limits<int>::max());

[[noreturn]] void fail(const std::string& path, const std::string& format,
                       const std::string& what) {
  throw MeshFileError("mesh file " + path + " is not a valid " + format + " file: " + what);
}

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/// Shows a token in a message, shortened and with control bytes escaped.
std::string shown(const std::string& token) {
  std::string out = "'";
  for (size_t i = 0; i < token.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(token[i]);
    if (c < 0x20 || c >= 0x7f) {
      static const char* hex = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  if (token.size() > 40) out += "...";
  return out + "'";
}

/// Whitespace-separated tokens over the file, the way `std::istream >> x` sees them, plus
/// getline-style "rest of the line".
class Tokens {
 public:
  Tokens(const std::string& data, size_t pos) : data_(data), pos_(pos) {}
  /// The next token, or false at the end of the data.
  bool next(std::string& token) {
    while (pos_ < data_.size() && is_space(data_[pos_])) ++pos_;
    if (pos_ >= data_.size()) return false;
    const size_t start = pos_;
    while (pos_ < data_.size() && !is_space(data_[pos_])) ++pos_;
    token.assign(data_, start, pos_ - start);
    return true;
  }
  /// Skips to just after the next '\n' (std::getline).
  void rest_of_line() {
    const size_t eol = data_.find('\n', pos_);
    pos_ = eol == std::string::npos ? data_.size() : eol + 1;
  }
  size_t pos() const { return pos_; }

 private:
  const std::string& data_;
  size_t pos_;
};

/// A decimal integer without sign that fits in 32 bits (what `>> unsigned int` reads whole).
bool parse_uint32(const std::string& token, std::uint64_t& value) {
  if (token.empty() || token.size() > 10) return false;
  value = 0;
  for (char c : token) {
    if (c < '0' || c > '9') return false;
    value = value * 10 + static_cast<std::uint64_t>(c - '0');
  }
  return value <= 0xffffffffULL;
}

/// An optionally signed decimal integer (what `>> int` reads whole).
bool is_int_token(const std::string& token) {
  size_t i = (!token.empty() && (token[0] == '-' || token[0] == '+')) ? 1 : 0;
  if (i >= token.size() || token.size() - i > 10) return false;
  for (; i < token.size(); ++i) {
    if (token[i] < '0' || token[i] > '9') return false;
  }
  return true;
}

/// A finite decimal number in single-precision range, consumed whole (what `>> float`
/// reads without failing: no "nan", "inf" or hexadecimal, which std::num_get rejects).
bool is_float_token(const std::string& token) {
  if (token.empty() || token.size() > 64) return false;
  for (char c : token) {
    if (!((c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == 'e' || c == 'E')) {
      return false;
    }
  }
  char* end = nullptr;
  const float value = std::strtof(token.c_str(), &end);
  return end == token.c_str() + token.size() && std::isfinite(value);
}

std::string first_line(const std::string& data, size_t& next) {
  const size_t eol = data.find('\n');
  next = eol == std::string::npos ? data.size() : eol + 1;
  std::string line = data.substr(0, eol == std::string::npos ? data.size() : eol);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

std::uint32_t load_u32_le(const std::string& data, size_t pos) {
  std::uint32_t v = 0;
  for (int b = 3; b >= 0; --b) v = (v << 8) | static_cast<unsigned char>(data[pos + b]);
  return v;
}

std::string count_text(std::uint64_t n) { return std::to_string(n); }

// ---- OFF --------------------------------------------------------------------------------

ExpectedCounts check_off(const std::string& path, const std::string& data) {
  const std::string format = "OFF";
  size_t body = 0;
  const std::string header = first_line(data, body);
  // [ST][C][N][4][n]OFF [BINARY], as OpenMesh's OFF reader parses the first line.
  size_t p = 0;
  bool texcoords = false, colors = false, normals = false;
  if (header.compare(p, 2, "ST") == 0) { texcoords = true; p += 2; }
  if (p < header.size() && header[p] == 'C') { colors = true; ++p; }
  if (p < header.size() && header[p] == 'N') { normals = true; ++p; }
  if (p < header.size() && (header[p] == '4' || header[p] == 'n')) {
    fail(path, format, "4OFF/nOFF (vertex dimension other than 3) is not supported");
  }
  if (header.compare(p, 3, "OFF") != 0) {
    fail(path, format, "the first line must be the OFF keyword, got " + shown(header));
  }
  std::string tail = header.substr(p + 3);
  while (!tail.empty() && is_space(tail.back())) tail.pop_back();
  const bool binary = tail == " BINARY";
  if (!tail.empty() && !binary) {
    fail(path, format, "the first line must hold only the OFF keyword (and BINARY); the "
                       "counts go on the next line, got " + shown(header));
  }

  ExpectedCounts expected;
  if (binary) {
    // Little-endian 32-bit counts and records, as OpenMesh reads them.
    if (data.size() < body + 12) fail(path, format, "truncated: the counts are missing");
    const std::uint64_t nv = load_u32_le(data, body);
    const std::uint64_t nf = load_u32_le(data, body + 4);
    size_t pos = body + 12;
    const std::uint64_t vertex_bytes = 12 + (normals ? 12 : 0) + (colors ? 12 : 0) +
                                       (texcoords ? 8 : 0);
    if (nv > kMaxVertices || nv > (data.size() - pos) / vertex_bytes) {
      fail(path, format, "the header claims " + count_text(nv) + " vertices but the file has "
                         "room for at most " + count_text((data.size() - pos) / vertex_bytes));
    }
    pos += static_cast<size_t>(nv * vertex_bytes);
    if (nf > (data.size() - pos) / 16) {
      fail(path, format, "the header claims " + count_text(nf) + " faces but the file has "
                         "room for at most " + count_text((data.size() - pos) / 16));
    }
    for (std::uint64_t f = 0; f < nf; ++f) {
      if (data.size() - pos < 4) fail(path, format, "truncated at face " + count_text(f));
      const std::uint64_t k = load_u32_le(data, pos);
      pos += 4;
      if (k < 3) fail(path, format, "face " + count_text(f) + " has " + count_text(k) +
                                    " corners (a face needs at least 3)");
      if (k > (data.size() - pos) / 4) {
        fail(path, format, "truncated at face " + count_text(f) + ", which claims " +
                           count_text(k) + " corners");
      }
      for (std::uint64_t j = 0; j < k; ++j, pos += 4) {
        const std::uint64_t index = load_u32_le(data, pos);
        if (index >= nv) {
          fail(path, format, "face " + count_text(f) + " has vertex index " +
                             count_text(index) + ", out of range [0, " + count_text(nv) + ")");
        }
      }
    }
    expected.vertices = static_cast<Index>(nv);
    expected.polygons = static_cast<Index>(nf);
    return expected;
  }

  Tokens tokens(data, body);
  std::string token;
  std::uint64_t counts[3] = {0, 0, 0};
  for (int c = 0; c < 3; ++c) {
    if (!tokens.next(token) || !parse_uint32(token, counts[c])) {
      fail(path, format, "the line after OFF must hold three non-negative integers (vertex, "
                         "face and edge counts), got " + (token.empty() ? std::string("nothing")
                                                                        : shown(token)));
    }
  }
  const std::uint64_t nv = counts[0], nf = counts[1];
  // Each vertex takes at least 6 bytes ("0 0 0\n"), each face at least 8 ("3 0 1 2\n"):
  // refuse absurd counts before walking.
  const std::uint64_t room = data.size() - tokens.pos();
  if (nv > kMaxVertices || nv > room / 5 + 1) {
    fail(path, format, "the header claims " + count_text(nv) + " vertices, more than a file of " +
                       count_text(data.size()) + " bytes can hold");
  }
  if (nf > room / 7 + 1) {
    fail(path, format, "the header claims " + count_text(nf) + " faces, more than a file of " +
                       count_text(data.size()) + " bytes can hold");
  }
  const int coordinates = normals ? 6 : 3;
  for (std::uint64_t v = 0; v < nv; ++v) {
    for (int c = 0; c < coordinates; ++c) {
      if (!tokens.next(token)) {
        fail(path, format, "truncated: the header promises " + count_text(nv) +
                           " vertices, the file ends in vertex " + count_text(v));
      }
      if (!is_float_token(token)) {
        fail(path, format, "vertex " + count_text(v) + " has a non-numeric or non-finite "
                           "value " + shown(token));
      }
    }
    tokens.rest_of_line();  // colours, texture coordinates (OpenMesh reads them by line)
  }
  for (std::uint64_t f = 0; f < nf; ++f) {
    std::uint64_t k = 0;
    if (!tokens.next(token)) {
      fail(path, format, "truncated: the header promises " + count_text(nf) +
                         " faces, the file ends before face " + count_text(f));
    }
    if (!parse_uint32(token, k)) {
      fail(path, format, "face " + count_text(f) + " must start with its corner count, got " +
                         shown(token));
    }
    if (k < 3) fail(path, format, "face " + count_text(f) + " has " + count_text(k) +
                                  " corners (a face needs at least 3)");
    for (std::uint64_t j = 0; j < k; ++j) {
      std::uint64_t index = 0;
      if (!tokens.next(token)) {
        fail(path, format, "truncated in face " + count_text(f) + ", which claims " +
                           count_text(k) + " corners");
      }
      if (!parse_uint32(token, index) || index >= nv) {
        fail(path, format, "face " + count_text(f) + " has vertex index " + shown(token) +
                           ", not an integer in [0, " + count_text(nv) + ")");
      }
    }
    if (colors) tokens.rest_of_line();
  }
  expected.vertices = static_cast<Index>(nv);
  expected.polygons = static_cast<Index>(nf);
  return expected;
}

// ---- PLY --------------------------------------------------------------------------------

struct PlyType {
  const char* name;
  int size;
  bool is_float;
  bool is_signed;
};

// In the order OpenMesh's get_property_type tries them (it matters for "property a b" where
// both words are type names).
constexpr std::array<PlyType, 16> kPlyTypes = {{
    {"float32", 4, true, true}, {"float64", 8, true, true}, {"float", 4, true, true},
    {"double", 8, true, true},  {"int8", 1, false, true},   {"uint8", 1, false, false},
    {"char", 1, false, true},   {"uchar", 1, false, false}, {"int32", 4, false, true},
    {"uint32", 4, false, false}, {"int", 4, false, true},   {"uint", 4, false, false},
    {"int16", 2, false, true},  {"uint16", 2, false, false}, {"short", 2, false, true},
    {"ushort", 2, false, false},
}};

const PlyType* ply_type(const std::string& name) {
  for (const PlyType& t : kPlyTypes) {
    if (name == t.name) return &t;
  }
  return nullptr;
}

enum class PlyRole { other, coordinate, vertex_float, color, vertex_indices, texcoord, texnumber };

struct PlyProperty {
  std::string name;
  const PlyType* type = nullptr;        // scalar type, or the list's entry type
  const PlyType* index_type = nullptr;  // list count type; null for scalars
  PlyRole role = PlyRole::other;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

class PlyBytes {
 public:
  PlyBytes(const std::string& data, size_t pos, bool big_endian)
      : data_(data), pos_(pos), big_endian_(big_endian) {}
  size_t remaining() const { return data_.size() - pos_; }
  bool skip(std::uint64_t n) {
    if (n > remaining()) return false;
    pos_ += static_cast<size_t>(n);
    return true;
  }
  /// Reads an integer of type t (as OpenMesh's readInteger: signed types sign-extended, then
  /// stored in an unsigned int).
  bool integer(const PlyType& t, std::int64_t& value) {
    if (static_cast<size_t>(t.size) > remaining()) return false;
    std::uint64_t raw = 0;
    for (int b = 0; b < t.size; ++b) {
      const int at = big_endian_ ? b : t.size - 1 - b;
      raw = (raw << 8) | static_cast<unsigned char>(data_[pos_ + static_cast<size_t>(at)]);
    }
    pos_ += static_cast<size_t>(t.size);
    if (t.is_signed && (raw >> (8 * t.size - 1)) & 1) {
      value = static_cast<std::int64_t>(raw) - (std::int64_t(1) << (8 * t.size));
    } else {
      value = static_cast<std::int64_t>(raw);
    }
    return true;
  }

 private:
  const std::string& data_;
  size_t pos_;
  bool big_endian_;
};

ExpectedCounts check_ply(const std::string& path, const std::string& data) {
  const std::string format = "PLY";
  size_t after_magic = 0;
  std::string magic = first_line(data, after_magic);
  while (!magic.empty() && is_space(magic.back())) magic.pop_back();
  size_t lead = 0;
  while (lead < magic.size() && is_space(magic[lead])) ++lead;
  magic = magic.substr(lead);
  if (magic != "ply" && magic != "PLY") {
    fail(path, format, "the first line must be 'ply', got " + shown(magic));
  }
  Tokens tokens(data, after_magic);
  std::string keyword, file_type, version;
  if (!tokens.next(keyword) || !tokens.next(file_type) || !tokens.next(version) ||
      keyword != "format" || !is_float_token(version)) {
    fail(path, format, "the second line must be 'format <ascii|binary_little_endian|"
                       "binary_big_endian> <version>'");
  }
  const bool binary = file_type != "ascii";
  const bool big_endian = file_type == "binary_big_endian";
  if (binary && !big_endian && file_type != "binary_little_endian") {
    fail(path, format, "unsupported format " + shown(file_type));
  }

  std::vector<PlyElement> elements;
  bool has_end = false;
  size_t stream_pos = tokens.pos();  // where OpenMesh's tellg() is before the next keyword
  std::string last_keyword;
  while (tokens.next(keyword)) {
    if (keyword == "end_header") {
      has_end = true;
      break;
    }
    if (keyword == "comment") {
      tokens.rest_of_line();
    } else if (keyword == "element") {
      PlyElement element;
      std::string count;
      if (!tokens.next(element.name) || !tokens.next(count) ||
          !parse_uint32(count, element.count)) {
        fail(path, format, "'element " + element.name + "' must be followed by a count that is "
                           "a non-negative 32-bit integer, got " + shown(count));
      }
      for (const PlyElement& e : elements) {
        if ((element.name == "vertex" || element.name == "face") && e.name == element.name) {
          fail(path, format, "the header declares element '" + element.name + "' twice");
        }
      }
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty()) fail(path, format, "a property comes before any element");
      PlyElement& element = elements.back();
      PlyProperty property;
      std::string first, second;
      if (!tokens.next(first)) fail(path, format, "truncated property line");
      if (first == "list") {
        std::string index_type, entry_type;
        if (!tokens.next(index_type) || !tokens.next(entry_type) ||
            !tokens.next(property.name)) {
          fail(path, format, "truncated list property");
        }
        if (index_type != "uint8" && index_type != "uint16" && index_type != "uchar" &&
            index_type != "int") {
          fail(path, format, "list count type " + shown(index_type) + " is not supported "
                             "(uchar, uint8, uint16 or int)");
        }
        property.index_type = ply_type(index_type);
        property.type = ply_type(entry_type);
        if (property.type == nullptr) fail(path, format, "unknown type " + shown(entry_type));
        if (element.name == "face" &&
            (property.name == "vertex_indices" || property.name == "vertex_index")) {
          property.role = PlyRole::vertex_indices;
          if (!element.properties.empty()) {
            fail(path, format, "face properties before vertex_indices are not supported");
          }
          if (property.type->is_float) {
            fail(path, format, "vertex_indices must hold integers, got " + shown(entry_type));
          }
        } else if (element.name == "face" && property.name == "texcoord") {
          property.role = PlyRole::texcoord;
        } else {
          fail(path, format, "list property '" + property.name + "' of element '" +
                             element.name + "' is not supported");
        }
      } else {
        if (!tokens.next(second)) fail(path, format, "truncated property line");
        for (const PlyType& t : kPlyTypes) {
          if (first == t.name || second == t.name) {
            property.type = &t;
            break;
          }
        }
        if (property.type == nullptr) {
          fail(path, format, "property " + shown(first + " " + second) + " has no known type");
        }
        property.name = ply_type(first) != nullptr ? second : first;
        const std::string& n = property.name;
        if (element.name == "vertex") {
          if (n == "x" || n == "y" || n == "z") property.role = PlyRole::coordinate;
          else if (n == "nx" || n == "ny" || n == "nz" || n == "u" || n == "v" || n == "s" ||
                   n == "t") property.role = PlyRole::vertex_float;
          else if (n == "red" || n == "green" || n == "blue" || n == "alpha" ||
                   n == "diffuse_red" || n == "diffuse_green" || n == "diffuse_blue")
            property.role = PlyRole::color;
        } else if (element.name == "face") {
          if (n == "red" || n == "green" || n == "blue" || n == "alpha")
            property.role = PlyRole::color;
          else if (n == "texnumber") property.role = PlyRole::texnumber;
        }
        if (binary && (property.role == PlyRole::coordinate ||
                       property.role == PlyRole::vertex_float) && !property.type->is_float) {
          fail(path, format, "binary vertex property '" + n + "' must be float or double");
        }
        if (binary && property.role == PlyRole::texnumber && property.type->is_float) {
          fail(path, format, "binary face property 'texnumber' must be an integer");
        }
      }
      element.properties.push_back(property);
    }
    // Any other keyword is skipped, one token at a time, as OpenMesh does.
    last_keyword = keyword;
    stream_pos = tokens.pos();
  }
  if (!has_end) fail(path, format, "the header has no end_header (truncated?)");

  const PlyElement* vertex = nullptr;
  const PlyElement* face = nullptr;
  for (const PlyElement& e : elements) {
    if (e.name == "vertex") vertex = &e;
    if (e.name == "face") face = &e;
  }
  if (vertex == nullptr) fail(path, format, "there is no vertex element");
  if (face != nullptr && face < vertex) {
    fail(path, format, "the face element must come after the vertex element");
  }
  for (const char* axis : {"x", "y", "z"}) {
    int found = 0;
    for (const PlyProperty& p : vertex->properties) found += p.name == axis;
    if (found != 1) fail(path, format, std::string("the vertex element must have exactly one "
                                                   "property '") + axis + "'");
  }
  if (vertex->count > kMaxVertices) {
    fail(path, format, "the header claims " + count_text(vertex->count) +
                       " vertices, more than blendcore supports (2^31 - 1)");
  }
  if (face != nullptr) {
    bool has_indices = false;
    for (const PlyProperty& p : face->properties) has_indices |= p.role == PlyRole::vertex_indices;
    if (!has_indices) fail(path, format, "the face element has no vertex_indices list");
  }
  const std::uint64_t nv = vertex->count;

  // Plausibility before the walk (every element instance with a property takes at least a
  // byte), so that absurd counts fail here, in O(1), and property-less elements stay cheap.
  const std::uint64_t room = data.size() - tokens.pos();
  for (const PlyElement& e : elements) {
    if (e.count > room + 1) {
      fail(path, format, "the header claims " + count_text(e.count) + " " + e.name +
                         " elements, more than a file of " + count_text(data.size()) +
                         " bytes can hold");
    }
    if (&e == face) break;
  }

  ExpectedCounts expected;
  expected.vertices = static_cast<Index>(nv);
  expected.polygons = face != nullptr ? static_cast<Index>(face->count) : 0;

  if (binary) {
    // OpenMesh seeks to 12 (or, after "\r\n", 14) bytes past the end of the token before
    // end_header; the data must really start there.
    const bool crlf = stream_pos + 1 < data.size() && data[stream_pos] == '\r' &&
                      data[stream_pos + 1] == '\n';
    const size_t openmesh_start = stream_pos + (crlf ? 14 : 12);
    size_t true_start = tokens.pos();
    if (true_start < data.size() && data[true_start] == '\r') ++true_start;
    if (true_start < data.size() && data[true_start] == '\n') ++true_start;
    if (last_keyword == "comment" || openmesh_start != true_start) {
      fail(path, format, "a binary PLY header must end with a property or element line and "
                         "'end_header' on its own line (OpenMesh would misread the data)");
    }
    PlyBytes bytes(data, true_start, big_endian);
    for (const PlyElement& e : elements) {
      for (std::uint64_t i = 0; i < e.count; ++i) {
        for (const PlyProperty& p : e.properties) {
          if (p.index_type == nullptr) {
            if (!bytes.skip(static_cast<std::uint64_t>(p.type->size))) {
              fail(path, format, "truncated in " + e.name + " " + count_text(i) + " of " +
                                 count_text(e.count));
            }
            continue;
          }
          std::int64_t k = 0;
          if (!bytes.integer(*p.index_type, k)) {
            fail(path, format, "truncated in " + e.name + " " + count_text(i));
          }
          const std::uint64_t items = static_cast<std::uint32_t>(k);  // OpenMesh: unsigned
          if (p.role == PlyRole::vertex_indices && (k < 3 || k > 0xffffffffLL)) {
            fail(path, format, "face " + count_text(i) + " has " + std::to_string(k) +
                               " corners (a face needs at least 3)");
          }
          if (items > bytes.remaining() / static_cast<std::uint64_t>(p.type->size)) {
            fail(path, format, "truncated in " + e.name + " " + count_text(i) +
                               ", whose list '" + p.name + "' claims " + count_text(items) +
                               " entries");
          }
          if (p.role != PlyRole::vertex_indices) {
            bytes.skip(items * static_cast<std::uint64_t>(p.type->size));
            continue;
          }
          for (std::uint64_t j = 0; j < items; ++j) {
            std::int64_t index = 0;
            bytes.integer(*p.type, index);
            if (static_cast<std::uint64_t>(static_cast<std::uint32_t>(index)) >= nv ||
                index < 0) {
              fail(path, format, "face " + count_text(i) + " has vertex index " +
                                 std::to_string(index) + ", out of range [0, " +
                                 count_text(nv) + ")");
            }
          }
        }
      }
      if (&e == face) break;  // OpenMesh stops reading after the faces
    }
    return expected;
  }

  std::string token;
  for (const PlyElement& e : elements) {
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const PlyProperty& p : e.properties) {
        auto need = [&](const char* what) {
          if (!tokens.next(token)) {
            fail(path, format, "truncated: the header promises " + count_text(e.count) + " " +
                               e.name + " elements, the file ends in " + e.name + " " +
                               count_text(i) + " (" + what + ")");
          }
        };
        need(p.name.c_str());
        if (p.index_type == nullptr) {
          bool ok = true;
          if (e.name == "vertex" && p.role == PlyRole::coordinate) ok = is_float_token(token);
          else if (p.role == PlyRole::vertex_float) ok = is_float_token(token);
          else if (p.role == PlyRole::color) {
            ok = p.type->is_float ? is_float_token(token) : is_int_token(token);
          } else if (p.role == PlyRole::texnumber) {
            std::uint64_t value = 0;
            ok = parse_uint32(token, value);
          }
          if (!ok) {
            fail(path, format, e.name + " " + count_text(i) + " has a malformed, non-numeric or "
                               "non-finite value " + shown(token) + " for '" + p.name + "'");
          }
          continue;
        }
        std::uint64_t k = 0;
        if (!parse_uint32(token, k)) {
          fail(path, format, e.name + " " + count_text(i) + ": the length of list '" + p.name +
                             "' must be a non-negative integer, got " + shown(token));
        }
        if (p.role == PlyRole::vertex_indices && k < 3) {
          fail(path, format, "face " + count_text(i) + " has " + count_text(k) +
                             " corners (a face needs at least 3)");
        }
        for (std::uint64_t j = 0; j < k; ++j) {
          need(p.name.c_str());
          if (p.role != PlyRole::vertex_indices) continue;
          std::uint64_t index = 0;
          if (!parse_uint32(token, index) || index >= nv) {
            fail(path, format, "face " + count_text(i) + " has vertex index " + shown(token) +
                               ", not an integer in [0, " + count_text(nv) + ")");
          }
        }
      }
    }
    if (&e == face) break;
  }
  return expected;
}

// ---- STL --------------------------------------------------------------------------------

ExpectedCounts check_stl(const std::string& path, const std::string& data) {
  const std::string format = "STL";
  // OpenMesh reads an .stl as binary exactly when its size is 84 + 50 n for the n in the
  // header, otherwise as ASCII.
  if (data.size() >= 84) {
    const std::uint64_t n = load_u32_le(data, 80);
    if (84 + 50 * n == data.size()) {
      for (std::uint64_t f = 0; f < n; ++f) {
        for (int c = 0; c < 9; ++c) {
          float value;
          std::memcpy(&value, data.data() + 84 + 50 * f + 12 + 4 * c, 4);
          if (!std::isfinite(value)) {
            fail(path, format, "facet " + count_text(f) + " has a non-finite coordinate");
          }
        }
      }
      return {};
    }
  }
  // ASCII: a line containing "outer" starts a facet; OpenMesh reads the next three lines as
  // "vertex x y z" whatever they hold.
  size_t pos = 0;
  std::uint64_t line_number = 0;
  auto next_line = [&](std::string& line) {
    if (pos >= data.size()) return false;
    const size_t eol = data.find('\n', pos);
    const size_t end = eol == std::string::npos ? data.size() : eol;
    line.assign(data, pos, end - pos);
    pos = eol == std::string::npos ? data.size() : eol + 1;
    ++line_number;
    return true;
  };
  std::string line;
  while (next_line(line)) {
    if (line.find("outer") == std::string::npos && line.find("OUTER") == std::string::npos) {
      continue;
    }
    const std::uint64_t facet_line = line_number;
    for (int corner = 0; corner < 3; ++corner) {
      if (!next_line(line)) {
        fail(path, format, "truncated: the facet of line " + count_text(facet_line) +
                           " has fewer than three vertex lines");
      }
      Tokens t(line, 0);
      std::string word, x, y, z;
      if (!t.next(word) || !t.next(x) || !t.next(y) || !t.next(z) || !is_float_token(x) ||
          !is_float_token(y) || !is_float_token(z)) {
        fail(path, format, "line " + count_text(line_number) + " must be 'vertex x y z' with "
                           "finite numbers, got " + shown(line));
      }
    }
  }
  return {};
}

// ---- OBJ --------------------------------------------------------------------------------

/// OpenMesh's OBJ reader asserts (aborting the process; Debian builds it with assertions)
/// when a face corner gives a texture index before any corner of the line gave a vertex
/// index, e.g. "f /1 2 3". This walks the corners of one `f` line the way it does.
bool obj_face_line_would_assert(const std::string& line, size_t start) {
  Tokens corners(line, start);
  std::string corner;
  bool has_vertex = false;
  // Whether `std::istringstream(s) >> int` succeeds: an optional sign, at least one digit,
  // and a value that fits an int (an overflowing one fails, so OpenMesh skips that corner:
  // "f 77777777777 /1" then reaches the texture index with no vertex).
  auto parses_as_int = [](const std::string& s) {
    const bool negative = !s.empty() && s[0] == '-';
    size_t i = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? 1 : 0;
    if (i >= s.size() || s[i] < '0' || s[i] > '9') return false;
    const long long limit = negative ? -static_cast<long long>(INT_MIN) : INT_MAX;
    long long value = 0;
    for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {
      value = 10 * value + (s[i] - '0');
      if (value > limit) return false;
    }
    return true;
  };
  while (corners.next(corner)) {
    int component = 0;
    std::string rest = corner;
    do {
      const size_t slash = rest.find('/');
      bool store = true;
      if (slash != std::string::npos) {
        const bool empty = slash == 0;
        rest = rest.substr(slash + 1);
        if (empty) {
          ++component;
          continue;
        }
      } else {
        store = parses_as_int(rest);
        rest.clear();
        if (!store) continue;
      }
      if (component == 0) has_vertex = true;
      if (component == 1 && !has_vertex) return true;
      ++component;
    } while (!rest.empty());
  }
  return false;
}

ExpectedCounts check_obj(const std::string& path, const std::string& data) {
  ExpectedCounts expected;
  expected.vertices = 0;
  expected.polygons = 0;
  size_t pos = 0;
  while (pos < data.size()) {
    const size_t eol = data.find('\n', pos);
    const size_t end = eol == std::string::npos ? data.size() : eol;
    // As OpenMesh's OBJ reader sees a line: trimmed of " \t\r\n", skipped if empty, a
    // comment or starting with other whitespace, then `stream >> keyword`.
    std::string line = data.substr(pos, end - pos);
    const size_t first_char = line.find_first_not_of(" \t\r\n");
    const size_t last_char = line.find_last_not_of(" \t\r\n");
    line = first_char == std::string::npos ? std::string()
                                           : line.substr(first_char, last_char - first_char + 1);
    if (!line.empty() && line[0] != '#' && !is_space(line[0])) {
      size_t k = 0;
      while (k < line.size() && !is_space(line[k])) ++k;
      const std::string keyword = line.substr(0, k);
      const std::string rest = line.substr(k);
      if (keyword == "v") ++expected.vertices;
      if (keyword == "f") {
        ++expected.polygons;
        if (obj_face_line_would_assert(rest, 0)) {
          fail(path, "OBJ", "face " + std::to_string(expected.polygons - 1) +
                            " has a corner with a texture or normal index but no vertex "
                            "index (e.g. 'f /1 ...')");
        }
      }
      // OpenMesh opens "<folder>/" + the trimmed rest of an mtllib line; read_mesh checks
      // that it is not a FIFO or device before OpenMesh gets there.
      if (keyword == "mtllib") {
        const size_t a = rest.find_first_not_of(" \t\r\n");
        const size_t b = rest.find_last_not_of(" \t\r\n");
        if (a != std::string::npos) expected.material_libraries.push_back(rest.substr(a, b - a + 1));
      }
    }
    pos = eol == std::string::npos ? data.size() : eol + 1;
  }
  return expected;
}

}  // namespace

ExpectedCounts check_mesh_file(const std::string& path, const std::string& extension,
                               const std::string& data) {
  if (extension == ".off") return check_off(path, data);
  if (extension == ".ply") return check_ply(path, data);
  if (extension == ".stl") return check_stl(path, data);
  return check_obj(path, data);
}

}  // namespace blendcore::detail
