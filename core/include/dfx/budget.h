// SPDX-License-Identifier: Apache-2.0
// The memory budget (docs/design.md §14): every allocation whose size a file
// or a parameter decides — an image read (its header's width × height ×
// channels × bytes), a frame list, droplet meshes, photons — is estimated
// before it is made and compared with one process-wide limit, so a hostile
// header or a typo fails with a message naming the input and the estimate
// instead of crashing inside a library or swapping the machine to death.
//
// The limit defaults to half the memory the process may use (the physical RAM,
// or the cgroup's memory.max when lower); dfxtool --maxmem sets it. Estimates
// are doubles, so a product of hostile sizes cannot overflow.
#pragma once

#include <cstdint>
#include <string>

namespace dfx {

/// The memory the process may use: physical RAM, or the cgroup limit if lower.
std::uint64_t usable_memory_bytes();
/// The default budget: half of usable_memory_bytes().
std::uint64_t default_memory_budget();

/// The current budget in bytes (the default until set_memory_budget).
std::uint64_t memory_budget();
/// Set the budget (dfxtool --maxmem); 0 restores the default. `source` says
/// where it came from, for messages ("--maxmem 2G").
void set_memory_budget(std::uint64_t bytes, const std::string& source = {});
/// "11.7 GiB (half of the 23.4 GiB of memory; --maxmem to change)" or "1 GiB (--maxmem 1G)".
std::string describe_memory_budget();

/// Read a size: a number with an optional binary unit K, M, G, T (KiB, …;
/// "1.5G", "512M", "4096k", "1000000"). False for junk, a negative or a
/// non-finite value, or more than 2^62 bytes.
bool parse_memory_size(const std::string& text, std::uint64_t& bytes);
/// "37.3 GiB", "512 MiB", "12 bytes".
std::string format_bytes(double bytes);

/// True when an allocation of `bytes` fits the budget. Otherwise false with
/// `*why` = "<what> would need 37.3 GiB, more than the memory budget of …".
/// `what` names the input and the sizes the estimate comes from, e.g.
/// "'big.tif' (100000x100000, 1 channel, as float)".
bool check_memory(double bytes, const std::string& what, std::string* why);

} // namespace dfx
