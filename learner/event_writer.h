// TensorBoard event files: `RUN_DIR/events.out.tfevents.<time>.<host>` with TFRecord framing
// (uint64 length, masked CRC32C of the length, data, masked CRC32C of the data; all little
// endian) around serialized tensorboard.Event messages. The first record carries the file
// version "brain.Event:2". Single-threaded.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <string_view>

namespace macmappo::learner {

// CRC32C (Castagnoli, reflected polynomial 0x82F63B78) of `bytes`.
uint32_t Crc32c(std::string_view bytes);
// The TFRecord mask: ((crc >> 15) | (crc << 17)) + 0xa282ead8.
uint32_t MaskCrc(uint32_t crc);

class EventWriter {
 public:
  // Creates a new event file in `dir` (created if needed) and writes the file-version record.
  // Throws std::runtime_error when the file cannot be written.
  explicit EventWriter(const std::string& dir);

  // Appends one scalar summary at `step`.
  void AddScalar(const std::string& tag, double value, int64_t step);
  // Flushes to disk.
  void Flush();
  const std::string& path() const { return path_; }

 private:
  void WriteRecord(const std::string& data);

  std::string path_;
  std::ofstream out_;
};

}  // namespace macmappo::learner
