// SHA-256 through OpenSSL's libcrypto (EVP), loaded at the first digest: libcrypto is 3 400
// relocations that a process hashing nothing (fk, identify) would pay at start-up if it were
// linked. bench/bench_ingest.cpp measures it against the hand-written FIPS 180-4 code it replaced
// (bench/reference/sha256_own.cpp); docs/decisions.md has the figures.
#include "kincal/sha256.hpp"

#include <dlfcn.h>
#include <openssl/evp.h>

#include "kincal/error.hpp"

namespace kincal {

namespace {

struct Crypto {
  decltype(&EVP_Digest) digest = nullptr;
  decltype(&EVP_sha256) sha256 = nullptr;
};

const Crypto& crypto() {
  static const Crypto c = [] {
    // Debian 12's libssl3 (the soname of OpenSSL 3); kept loaded until exit.
    void* handle = dlopen("libcrypto.so.3", RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = dlerror();
      throw IoError(std::string("libcrypto.so.3: cannot load OpenSSL's libcrypto for SHA-256: ") + (why ? why : "?") +
                    " (hint: install libssl3)");
    }
    Crypto out;
    out.digest = reinterpret_cast<decltype(&EVP_Digest)>(dlsym(handle, "EVP_Digest"));
    out.sha256 = reinterpret_cast<decltype(&EVP_sha256)>(dlsym(handle, "EVP_sha256"));
    if (out.digest == nullptr || out.sha256 == nullptr) {
      throw IoError("libcrypto.so.3: EVP_Digest or EVP_sha256 missing");
    }
    return out;
  }();
  return c;
}

}  // namespace

std::string sha256Hex(std::string_view bytes) {
  const Crypto& c = crypto();
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  if (c.digest(bytes.data(), bytes.size(), md, &size, c.sha256(), nullptr) != 1 || size != 32) {
    throw IoError("SHA-256: EVP_Digest failed");
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out(64, '0');
  for (unsigned int i = 0; i < 32; ++i) {
    out[2 * i] = kHex[md[i] >> 4];
    out[2 * i + 1] = kHex[md[i] & 15];
  }
  return out;
}

}  // namespace kincal
