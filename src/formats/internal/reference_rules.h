// What the two forms of a reference file (reference_io.h) share: the rules a loaded set
// obeys, and the binary form's reader, which reference_io.cc dispatches to.
#pragma once

#include <string>
#include <string_view>

#include "rackdet/formats/reference_io.h"

namespace rackdet::internal {

/// [-] how far a text normal's |n| may be from 1 (it is normalized when read).
constexpr double kTextNormalTolerance = 1e-3;
/// [-] how far a binary normal's |n| may be from 1 (checked as |n|^2 within twice this): it
/// is stored normalized, as loaded.
constexpr double kBinaryNormalTolerance = 1e-9;

/// True if `data` starts with the binary magic, or is a non-empty start of it (a truncated
/// binary file, reported as such rather than as a text file with a bad header).
bool LooksBinary(std::string_view data);

/// A name the text form can hold as one token: non-empty, no white space.
bool IsTokenName(std::string_view name);

/// The binary form; throws FormatError (source:byte offset: what).
ReferenceSet ParseBinaryReferences(std::string_view data, const std::string& source);

}  // namespace rackdet::internal
