// The byte order of the target, for the word-at-a-time tricks on byte arrays (a word's
// first byte in memory is its lowest on a little-endian machine). Private to rackdet_detect.
#pragma once

namespace rackdet::internal {

#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && \
    __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
inline constexpr bool kLittleEndian = true;
#else
inline constexpr bool kLittleEndian = false;
#endif

}  // namespace rackdet::internal
