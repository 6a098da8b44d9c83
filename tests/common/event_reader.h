// An independent reader of TensorBoard event files for tests: its own CRC32C and protobuf wire
// decoding (nothing shared with learner/event_writer).
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace macmappo::testing_events {

// bitwise CRC32C, independent of the table-driven one under test
inline uint32_t RefCrc32c(const std::string& s) {
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0x82F63B78u & (0u - (c & 1u)));
  }
  return ~c;
}
inline uint32_t RefMask(uint32_t c) { return ((c >> 15) | (c << 17)) + 0xa282ead8u; }

// minimal protobuf wire reader
struct Wire {
  const std::string& s;
  size_t i = 0;
  bool done() const { return i >= s.size(); }
  uint64_t Varint() {
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const uint8_t b = static_cast<uint8_t>(s.at(i++));
      v |= static_cast<uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) break;
    }
    return v;
  }
  std::string Bytes() {
    const size_t n = Varint();
    std::string out = s.substr(i, n);
    i += n;
    return out;
  }
  template <typename T>
  T Fixed() {
    T v;
    std::memcpy(&v, s.data() + i, sizeof(T));
    i += sizeof(T);
    return v;
  }
};

struct ParsedEvent {
  double wall_time = 0;
  int64_t step = 0;
  std::string file_version;
  std::string tag;
  float value = 0;
};

inline ParsedEvent ParseEvent(const std::string& data) {
  ParsedEvent e;
  Wire w{data};
  while (!w.done()) {
    const uint64_t key = w.Varint();
    const int field = static_cast<int>(key >> 3);
    if (field == 1) e.wall_time = w.Fixed<double>();
    else if (field == 2) e.step = static_cast<int64_t>(w.Varint());
    else if (field == 3) e.file_version = w.Bytes();
    else if (field == 5) {
      const std::string summary = w.Bytes();
      Wire sw{summary};
      while (!sw.done()) {
        sw.Varint();  // field 1: Value
        const std::string value = sw.Bytes();
        Wire vw{value};
        while (!vw.done()) {
          const uint64_t k = vw.Varint();
          if ((k >> 3) == 1) e.tag = vw.Bytes();
          else if ((k >> 3) == 2) e.value = vw.Fixed<float>();
        }
      }
    } else {
      ADD_FAILURE() << "unexpected field " << field;
      break;
    }
  }
  return e;
}


// Every event of the file at `path`, each record's two CRCs checked (a failure is reported).
inline std::vector<ParsedEvent> ReadEventFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  std::vector<ParsedEvent> events;
  size_t i = 0;
  while (i < bytes.size()) {
    if (i + 12 > bytes.size()) {
      ADD_FAILURE() << path << ": a truncated record header at byte " << i;
      break;
    }
    uint64_t len;
    uint32_t len_crc, data_crc;
    std::memcpy(&len, bytes.data() + i, 8);
    std::memcpy(&len_crc, bytes.data() + i + 8, 4);
    EXPECT_EQ(len_crc, RefMask(RefCrc32c(bytes.substr(i, 8))));
    if (i + 12 + len + 4 > bytes.size()) {
      ADD_FAILURE() << path << ": a truncated record at byte " << i;
      break;
    }
    const std::string data = bytes.substr(i + 12, len);
    std::memcpy(&data_crc, bytes.data() + i + 12 + len, 4);
    EXPECT_EQ(data_crc, RefMask(RefCrc32c(data)));
    events.push_back(ParseEvent(data));
    i += 12 + len + 4;
  }
  return events;
}

}  // namespace macmappo::testing_events
