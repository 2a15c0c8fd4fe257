#include "util/hash.h"

#include <xxhash.h>

#include <cstdio>

namespace dmask {

uint64_t Checksum64(const void* data, size_t size) { return XXH3_64bits(data, size); }

std::string Hash128::ToHex() const {
  char text[33];
  std::snprintf(text, sizeof(text), "%016llx%016llx", static_cast<unsigned long long>(high),
                static_cast<unsigned long long>(low));
  return text;
}

Hasher128::Hasher128() : state_(XXH3_createState()) { XXH3_128bits_reset(state_); }

Hasher128::~Hasher128() { XXH3_freeState(state_); }

void Hasher128::Update(const void* data, size_t size) { XXH3_128bits_update(state_, data, size); }

void Hasher128::Update(std::string_view text) { Update(text.data(), text.size()); }

void Hasher128::UpdateField(std::string_view text) {
  const uint64_t size = text.size();
  UpdatePod(size);
  Update(text);
}

Hash128 Hasher128::Finish() const {
  const XXH128_hash_t hash = XXH3_128bits_digest(state_);
  return Hash128{hash.high64, hash.low64};
}

}  // namespace dmask
