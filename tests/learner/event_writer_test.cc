// Reads an event file back with an independent parser (its own CRC32C and protobuf wire decoding).
#include "learner/event_writer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace macmappo::learner {
namespace {

namespace fs = std::filesystem;

// bitwise CRC32C, independent of the table-driven one under test
uint32_t RefCrc32c(const std::string& s) {
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0x82F63B78u & (0u - (c & 1u)));
  }
  return ~c;
}
uint32_t RefMask(uint32_t c) { return ((c >> 15) | (c << 17)) + 0xa282ead8u; }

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

ParsedEvent ParseEvent(const std::string& data) {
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

TEST(EventWriterTest, Crc32cMatchesTheStandardTestVector) {
  EXPECT_EQ(Crc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(RefCrc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(Crc32c(""), 0u);
  EXPECT_EQ(MaskCrc(0x12345678u), RefMask(0x12345678u));
}

TEST(EventWriterTest, RecordsAndScalarsReadBack) {
  const fs::path dir = fs::temp_directory_path() / ("events_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::string path;
  {
    EventWriter w(dir.string());
    path = w.path();
    w.AddScalar("train/return", -12.5, 1000);
    w.AddScalar("loss/value", 0.25, 2000);
    w.Flush();
  }
  EXPECT_NE(fs::path(path).filename().string().find("events.out.tfevents."), std::string::npos);
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  std::vector<ParsedEvent> events;
  size_t i = 0;
  while (i < bytes.size()) {
    ASSERT_LE(i + 12, bytes.size());
    uint64_t len;
    uint32_t len_crc, data_crc;
    std::memcpy(&len, bytes.data() + i, 8);
    std::memcpy(&len_crc, bytes.data() + i + 8, 4);
    EXPECT_EQ(len_crc, RefMask(RefCrc32c(bytes.substr(i, 8))));
    const std::string data = bytes.substr(i + 12, len);
    std::memcpy(&data_crc, bytes.data() + i + 12 + len, 4);
    EXPECT_EQ(data_crc, RefMask(RefCrc32c(data)));
    events.push_back(ParseEvent(data));
    i += 12 + len + 4;
  }
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].file_version, "brain.Event:2");
  EXPECT_GT(events[0].wall_time, 1.6e9);
  EXPECT_EQ(events[1].tag, "train/return");
  EXPECT_EQ(events[1].value, -12.5f);
  EXPECT_EQ(events[1].step, 1000);
  EXPECT_EQ(events[2].tag, "loss/value");
  EXPECT_EQ(events[2].value, 0.25f);
  EXPECT_EQ(events[2].step, 2000);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace macmappo::learner
