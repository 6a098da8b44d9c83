// Parsing of `key=value` overrides and typed values, with errors that name the key.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace macmappo::common {

// An ordered set of `key -> value` strings, as given on a command line or in a file.
using KeyValues = std::map<std::string, std::string>;

// Splits each "key=value" argument into `out`. Throws std::invalid_argument naming the argument
// when it has no '=' or an empty key, or when a key is given twice.
void ParseKeyValues(const std::vector<std::string>& args, KeyValues& out);

// Parses `text` as a whole decimal integer in [lo, hi]. Throws std::invalid_argument that names
// `key`, the bad text and the allowed range.
int64_t ParseInt(std::string_view key, std::string_view text, int64_t lo, int64_t hi);

// Parses `text` as a finite double in [lo, hi]. Throws std::invalid_argument naming `key`.
double ParseDouble(std::string_view key, std::string_view text, double lo, double hi);

// Parses true/false/1/0/yes/no/on/off. Throws std::invalid_argument naming `key`.
bool ParseBool(std::string_view key, std::string_view text);

// Returns `text` when it is one of `allowed`; otherwise throws std::invalid_argument naming
// `key` and listing the allowed values.
std::string ParseChoice(std::string_view key, std::string_view text,
                        const std::vector<std::string>& allowed);

// Joins `items` with ", " (for error messages).
std::string Join(const std::vector<std::string>& items);

}  // namespace macmappo::common
