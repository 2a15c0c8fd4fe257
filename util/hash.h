#pragma once

// Hashes used by the cache: a 64-bit checksum for records (XXH3-64) and a
// 128-bit content hash for sources and whole caches (XXH3-128). Neither is a
// cryptographic hash: they detect damage and change, not tampering.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

struct XXH3_state_s;

namespace dmask {

uint64_t Checksum64(const void* data, size_t size);

struct Hash128 {
  uint64_t high = 0;
  uint64_t low = 0;

  bool operator==(const Hash128& other) const { return high == other.high && low == other.low; }
  bool operator!=(const Hash128& other) const { return !(*this == other); }
  // 32 lowercase hex digits.
  std::string ToHex() const;
};

// Streaming XXH3-128. Not thread safe; one instance per stream.
class Hasher128 {
 public:
  Hasher128();
  ~Hasher128();
  Hasher128(const Hasher128&) = delete;
  Hasher128& operator=(const Hasher128&) = delete;

  void Update(const void* data, size_t size);
  void Update(std::string_view text);
  // Length-prefixed, so that ("ab","c") and ("a","bc") hash differently.
  void UpdateField(std::string_view text);
  template <typename T>
  void UpdatePod(const T& value) {
    Update(&value, sizeof(value));
  }
  Hash128 Finish() const;

 private:
  XXH3_state_s* state_;
};

}  // namespace dmask
