#include "renderer/java_properties.h"

#include <cstdint>
#include <vector>

namespace dmask {
namespace {

void AppendUtf8(uint32_t code, std::string* out) {
  if (code < 0x80) {
    out->push_back(static_cast<char>(code));
  } else if (code < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (code >> 6)));
    out->push_back(static_cast<char>(0x80 | (code & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xE0 | (code >> 12)));
    out->push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (code & 0x3F)));
  }
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Joins continued lines into logical lines (escapes still raw).
std::vector<std::string> LogicalLines(std::string_view text) {
  std::vector<std::string> lines;
  std::string current;
  bool continuing = false;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find_first_of("\r\n", start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    const size_t first = line.find_first_not_of(" \t\f");
    const bool comment = !continuing && first != std::string_view::npos &&
                         (line[first] == '#' || line[first] == '!');
    line = first == std::string_view::npos || comment ? std::string_view() : line.substr(first);
    size_t backslashes = 0;
    while (backslashes < line.size() && line[line.size() - 1 - backslashes] == '\\') {
      ++backslashes;
    }
    const bool continues = backslashes % 2 == 1;
    current.append(line.substr(0, line.size() - (continues ? 1 : 0)));
    if (!continues) {
      if (!current.empty()) lines.push_back(std::move(current));
      current.clear();
    }
    continuing = continues;
    if (end == text.size()) break;
    start = end + 1;
    if (text[end] == '\r' && start < text.size() && text[start] == '\n') ++start;
  }
  if (!current.empty()) lines.push_back(std::move(current));
  return lines;
}

// Decodes escapes of a key or value; Latin-1 bytes become UTF-8.
std::string Unescape(std::string_view raw) {
  std::string out;
  out.reserve(raw.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    const char c = raw[i];
    if (c != '\\' || i + 1 == raw.size()) {
      AppendUtf8(static_cast<uint8_t>(c), &out);
      continue;
    }
    const char next = raw[++i];
    switch (next) {
      case 't':
        out.push_back('\t');
        break;
      case 'n':
        out.push_back('\n');
        break;
      case 'r':
        out.push_back('\r');
        break;
      case 'f':
        out.push_back('\f');
        break;
      case 'u': {
        uint32_t code = 0;
        int digits = 0;
        while (digits < 4 && i + 1 < raw.size() && HexValue(raw[i + 1]) >= 0) {
          code = code * 16 + static_cast<uint32_t>(HexValue(raw[++i]));
          ++digits;
        }
        AppendUtf8(digits == 4 ? code : '?', &out);
        break;
      }
      default:
        AppendUtf8(static_cast<uint8_t>(next), &out);
        break;
    }
  }
  return out;
}

}  // namespace

std::map<std::string, std::string> ParseJavaProperties(std::string_view text) {
  std::map<std::string, std::string> properties;
  for (const std::string& line : LogicalLines(text)) {
    size_t key_end = 0;
    while (key_end < line.size()) {
      const char c = line[key_end];
      if (c == '\\') {
        key_end += 2;
        continue;
      }
      if (c == '=' || c == ':' || c == ' ' || c == '\t' || c == '\f') break;
      ++key_end;
    }
    key_end = std::min(key_end, line.size());
    size_t value_start = key_end;
    while (value_start < line.size() &&
           (line[value_start] == ' ' || line[value_start] == '\t' || line[value_start] == '\f')) {
      ++value_start;
    }
    if (value_start < line.size() && (line[value_start] == '=' || line[value_start] == ':')) {
      ++value_start;
      while (value_start < line.size() &&
             (line[value_start] == ' ' || line[value_start] == '\t' || line[value_start] == '\f')) {
        ++value_start;
      }
    }
    properties[Unescape(std::string_view(line).substr(0, key_end))] =
        Unescape(std::string_view(line).substr(value_start));
  }
  return properties;
}

}  // namespace dmask
