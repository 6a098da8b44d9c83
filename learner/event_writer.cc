#include "learner/event_writer.h"

#include <unistd.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <stdexcept>

#include "proto/tensorboard.pb.h"

namespace macmappo::learner {
namespace {

std::array<uint32_t, 256> MakeTable() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
    t[i] = c;
  }
  return t;
}

double WallTime() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

uint32_t Crc32c(std::string_view bytes) {
  static const std::array<uint32_t, 256> kTable = MakeTable();
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) c = kTable[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

uint32_t MaskCrc(uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

EventWriter::EventWriter(const std::string& dir) {
  std::filesystem::create_directories(dir);
  char host[256] = "localhost";
  ::gethostname(host, sizeof(host) - 1);
  path_ = (std::filesystem::path(dir) / ("events.out.tfevents." + std::to_string(static_cast<int64_t>(WallTime())) +
                                         "." + host + ".macmappo"))
              .string();
  out_.open(path_, std::ios::binary | std::ios::app);
  if (!out_) throw std::runtime_error("cannot write " + path_);
  tensorboard::Event e;
  e.set_wall_time(WallTime());
  e.set_file_version("brain.Event:2");
  WriteRecord(e.SerializeAsString());
  Flush();
}

void EventWriter::WriteRecord(const std::string& data) {
  // little-endian length and CRCs (this build targets little-endian x86-64 / arm64)
  const uint64_t len = data.size();
  const std::string len_bytes(reinterpret_cast<const char*>(&len), sizeof(len));
  const uint32_t len_crc = MaskCrc(Crc32c(len_bytes));
  const uint32_t data_crc = MaskCrc(Crc32c(data));
  out_.write(len_bytes.data(), 8);
  out_.write(reinterpret_cast<const char*>(&len_crc), 4);
  out_.write(data.data(), static_cast<std::streamsize>(data.size()));
  out_.write(reinterpret_cast<const char*>(&data_crc), 4);
}

void EventWriter::AddScalar(const std::string& tag, double value, int64_t step) {
  tensorboard::Event e;
  e.set_wall_time(WallTime());
  e.set_step(step);
  tensorboard::Summary::Value* v = e.mutable_summary()->add_value();
  v->set_tag(tag);
  v->set_simple_value(static_cast<float>(value));
  WriteRecord(e.SerializeAsString());
}

void EventWriter::Flush() { out_.flush(); }

}  // namespace macmappo::learner
