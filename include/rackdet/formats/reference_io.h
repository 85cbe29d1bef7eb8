// Reference view files (models/*.refs): the ICP references of one rack type, written by
// `rackdet reference` and loaded at start-up. There are two forms, told apart by their first
// bytes; every reader here takes either. Errors throw FormatError (scan_log.h) naming the
// file, the line (text) or the byte offset (binary) and what is wrong.
//
// Text form (one record per line; '#' comments and blank lines ignored), for people and tools:
//   rackdet-refs 1                                   (first non-comment line)
//   rack <rack-name>                                 (the rack type, once, before any view)
//   view <name> <x_m> <y_m> <yaw_rad> <point_count>  (viewpoint: T_rack_viewpoint)
//   p <x_m> <y_m> [<nx> <ny>]                        (point_count lines right after its view)
// Points are in the rack frame; the optional unit outward normal must be given for all points
// of a view or for none (normals are normalized when read). A view named "outline" is the
// full-outline single reference. Numbers are written with 6 decimals.
//
// Binary form (what the detector loads fast; `rackdet reference` writes it by default).
// Integers are little-endian; every double is its IEEE-754 binary64 bits, little-endian.
//   header, 32 bytes:
//     0  8 bytes  magic 89 52 44 52 45 46 53 0a ("\x89RDREFS\n")
//     8  u32      version, 1
//    12  u32      reserved, 0
//    16  u64      payload size [bytes]: the rest of the file
//    24  u64      checksum of the payload (BinaryReferenceChecksum)
//   payload:
//     str comment                 (str: u32 byte count, then the bytes; '\n' between lines)
//     str rack name
//     u32 view count (>= 1)
//     per view: str name; f64 x, y, yaw (T_rack_viewpoint); u32 point count n (>= 1);
//               u32 normals (0 or 1); n points (f64 x, f64 y); if normals, n (f64 nx, f64 ny)
// Names are non-empty without white space and view names unique, as in the text form; every
// double is finite and normals are unit (| |n|^2 - 1 | <= 2e-9: stored as loaded, normalized).
// The reader checks every size against the bytes left before allocating, so no file makes it
// allocate more than its own size.
#pragma once

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/detect/reference_view.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet {

struct ReferenceSet {
  std::string rack;  ///< rack type name
  std::vector<ReferenceView> views;
};

enum class ReferenceEncoding { kText, kBinary };

inline constexpr char kBinaryReferenceMagic[] = "\x89RDREFS\n";  ///< the first 8 bytes
inline constexpr std::uint32_t kBinaryReferenceVersion = 1;
inline constexpr std::size_t kBinaryReferenceHeaderSize = 32;  ///< [bytes]

/// The binary form's checksum of `payload`: h = 0xcbf29ce484222325, then for each 8-byte
/// little-endian word w (the last one padded with zero bytes) h = rotl(h ^ w, 29) *
/// 0x9e3779b97f4a7c15 (mod 2^64). Every step is invertible, so any change within one word
/// shows.
std::uint64_t BinaryReferenceChecksum(std::string_view payload);

/// Writes the text form; `comment` (may span lines) goes first as '#' lines.
void WriteReferences(std::ostream& out, const ReferenceSet& set, const std::string& comment = "");
/// Writes the binary form, lossless: the doubles of `set` exactly. `comment` is kept in the
/// file (readable with `head -c 400`) and skipped by the readers.
void WriteBinaryReferences(std::ostream& out, const ReferenceSet& set,
                           const std::string& comment = "");

/// `set` as the text form holds it (numbers rounded to 6 decimals, normals then normalized):
/// what WriteReferences then ParseReferences give.
ReferenceSet RoundToTextPrecision(const ReferenceSet& set);

/// Writes `path` in either form. The binary form is written from RoundToTextPrecision(set),
/// so both forms of the same set load to the same doubles. Throws std::runtime_error if the
/// file cannot be written.
void SaveReferences(const std::string& path, const ReferenceSet& set,
                    const std::string& comment = "",
                    ReferenceEncoding encoding = ReferenceEncoding::kText);

/// Either form. Throws FormatError on any malformed input; `source` names it in errors.
ReferenceSet ParseReferences(std::istream& in, const std::string& source);
ReferenceSet ParseReferences(std::string_view data, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened, FormatError if malformed.
ReferenceSet LoadReferences(const std::string& path);

}  // namespace rackdet
