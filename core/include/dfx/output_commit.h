// SPDX-License-Identifier: Apache-2.0
// Atomic outputs (docs/design.md §14). Every output of a command is written to
// a temporary beside its target and renamed only when the whole command has
// succeeded: a command that fails at its second -o leaves the first target as
// it was. --no-clobber renames with renameat2(RENAME_NOREPLACE) (or link +
// unlink where the file system lacks it), so two writers racing to one new
// name cannot both win. SIGTERM, SIGINT and SIGHUP remove the temporaries.
//
// A temporary is named ".<name>.dfxtmp-<pid>-<start>.<ext>": <start> is the
// process's start time (/proc/<pid>/stat), so a later run can tell that its
// writer is gone (no such process, or a different one under a reused pid) and
// remove it: remove_stale_temporaries() runs on every folder written to.
#pragma once

#include <string>
#include <vector>

namespace dfx {

/// The temporary for `target`, in its folder, named for this process.
std::string temporary_path_for(const std::string& target);

/// Register / unregister a temporary for removal on SIGTERM, SIGINT, SIGHUP
/// (at most 256 at a time; beyond that they are still removed on failure, not
/// on a signal).
void register_temporary(const std::string& path);
void unregister_temporary(const std::string& path);
/// Install the signal handlers (idempotent). The handler removes the
/// registered temporaries, then dies of the signal as it would have.
void install_temporary_cleanup();

/// Remove temporaries in `folder` whose writer is no longer running. Returns
/// how many were removed.
int remove_stale_temporaries(const std::string& folder);

/// Rename `from` to `to`, failing when `to` exists (atomically:
/// renameat2(RENAME_NOREPLACE), else link + unlink). `*existed` tells that
/// failure from the others.
bool rename_no_replace(
    const std::string& from, const std::string& to, bool* existed, std::string* error);

/// The outputs of one command: stage() each, then commit() once at the end or
/// abort() (the destructor aborts what was not committed).
class OutputCommit {
public:
    OutputCommit() = default;
    OutputCommit(const OutputCommit&) = delete;
    OutputCommit& operator=(const OutputCommit&) = delete;
    ~OutputCommit() { abort(); }

    /// A registered temporary to write `target` to. Staging the same target
    /// again drops the earlier temporary (the later -o wins, as it would have).
    std::string stage(const std::string& target, bool no_clobber);
    /// Where the staged contents of `target` are (empty when not staged), so
    /// a command that reads a file it wrote earlier reads what it wrote.
    std::string staged_temporary(const std::string& target) const;
    /// Rename every temporary to its target in order. --no-clobber targets
    /// that appeared meanwhile are kept and reported in `warnings`. On an
    /// error the remaining temporaries are removed (outputs renamed before it
    /// stay: renames of several files cannot be one atomic step).
    bool commit(std::vector<std::string>& warnings, std::string* error);
    /// Remove every temporary not yet committed.
    void abort();
    bool empty() const { return m_staged.empty(); }

private:
    struct Staged {
        std::string target, temporary, key;
        bool no_clobber = false;
    };
    std::vector<Staged> m_staged;
};

} // namespace dfx
