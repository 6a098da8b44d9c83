// Reads an event file back with an independent parser (its own CRC32C and protobuf wire decoding).
#include "learner/event_writer.h"

#include "tests/common/event_reader.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace macmappo::learner {
namespace {

namespace fs = std::filesystem;

using namespace ::macmappo::testing_events;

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
  const std::vector<ParsedEvent> events = ReadEventFile(path);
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
