// SPDX-License-Identifier: Apache-2.0
#pragma once
// Compile-time completeness of a table of names (one row per enumerator, row i for the
// enumerator of value i, checked by each table). The enumerators are listed once more in a
// switch without `default` (`is_enumerator`): one added to the enum does not compile there
// (-Wswitch, -Werror) until it is listed, and once listed this check wants its row.
#include <cstddef>

namespace pkmd {

// True when every value v of E (0..255) that is_enumerator accepts has a row (v < rows).
template <class E, class IsEnumerator>
constexpr bool every_enumerator_has_its_row(IsEnumerator is_enumerator, std::size_t rows) {
  for (unsigned v = 0; v < 256; ++v)
    if (is_enumerator(static_cast<E>(v)) && v >= rows) return false;
  return true;
}

}  // namespace pkmd
