#include "common/kv.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace macmappo::common {

void ParseKeyValues(const std::vector<std::string>& args, KeyValues& out) {
  for (const std::string& arg : args) {
    const size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw std::invalid_argument("bad override '" + arg + "': expected key=value");
    }
    std::string key = arg.substr(0, eq);
    if (out.count(key) != 0) {
      throw std::invalid_argument("override '" + key + "' given twice");
    }
    out.emplace(std::move(key), arg.substr(eq + 1));
  }
}

int64_t ParseInt(std::string_view key, std::string_view text, int64_t lo, int64_t hi) {
  int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size()) {
    throw std::invalid_argument(std::string(key) + "='" + std::string(text) +
                                "' is not an integer (allowed: " + std::to_string(lo) + ".." +
                                std::to_string(hi) + ")");
  }
  if (value < lo || value > hi) {
    throw std::invalid_argument(std::string(key) + "=" + std::to_string(value) +
                                " is out of range (allowed: " + std::to_string(lo) + ".." +
                                std::to_string(hi) + ")");
  }
  return value;
}

double ParseDouble(std::string_view key, std::string_view text, double lo, double hi) {
  // strtod needs a terminated buffer
  const std::string buffer(text);
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(buffer.c_str(), &end);
  const auto range = [&] {
    return " (allowed: " + std::to_string(lo) + " .. " + std::to_string(hi) + ")";
  };
  if (buffer.empty() || end != buffer.c_str() + buffer.size() || errno == ERANGE ||
      !std::isfinite(value)) {
    throw std::invalid_argument(std::string(key) + "='" + buffer + "' is not a finite number" +
                                range());
  }
  if (value < lo || value > hi) {
    throw std::invalid_argument(std::string(key) + "=" + buffer + " is out of range" + range());
  }
  return value;
}

bool ParseBool(std::string_view key, std::string_view text) {
  if (text == "true" || text == "1" || text == "yes" || text == "on") return true;
  if (text == "false" || text == "0" || text == "no" || text == "off") return false;
  throw std::invalid_argument(std::string(key) + "='" + std::string(text) +
                              "' is not a boolean (allowed: true, false, 1, 0, yes, no, on, off)");
}

std::string ParseChoice(std::string_view key, std::string_view text,
                        const std::vector<std::string>& allowed) {
  for (const std::string& a : allowed) {
    if (a == text) return a;
  }
  throw std::invalid_argument(std::string(key) + "='" + std::string(text) +
                              "' is not allowed (allowed: " + Join(allowed) + ")");
}

std::string Join(const std::vector<std::string>& items) {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) {
    if (i != 0) out += ", ";
    out += items[i];
  }
  return out;
}

}  // namespace macmappo::common
