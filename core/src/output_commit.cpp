// SPDX-License-Identifier: Apache-2.0
#include <dfx/output_commit.h>

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

namespace fs = std::filesystem;

namespace dfx {

namespace {

/// Field 22 of /proc/<pid>/stat: the start time in clock ticks since boot
/// ("" when the process does not exist).
std::string
process_start_time(long pid)
{
    std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
    std::string text;
    if (!std::getline(f, text))
        return "";
    const size_t close = text.rfind(')'); // the command name may hold spaces
    if (close == std::string::npos)
        return "";
    std::istringstream rest(text.substr(close + 1));
    std::string field;
    for (int k = 3; k <= 22; ++k) // fields after the name start at 3
        if (!(rest >> field))
            return "";
    return field;
}

const std::string&
own_tag()
{
    static const std::string tag = [] {
        const long pid = long(getpid());
        std::string start = process_start_time(pid);
        if (start.empty())
            start = "0";
        return std::to_string(pid) + "-" + start;
    }();
    return tag;
}

const char k_marker[] = ".dfxtmp-";

// Signal-safe registry of temporaries: fixed slots, each claimed by an atomic flag.
constexpr int k_slots = 256;
constexpr size_t k_path_max = 4096;
char g_paths[k_slots][k_path_max];
std::atomic<int> g_used[k_slots];
std::mutex g_register_mutex;

extern "C" void
remove_temporaries_and_die(int sig)
{
    for (int k = 0; k < k_slots; ++k)
        if (g_used[k].load() == 1)
            ::unlink(g_paths[k]);
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

} // namespace

std::string
temporary_path_for(const std::string& target_text)
{
    const fs::path target(target_text);
    const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    // The extension stays last: writers are chosen by it.
    return (
        dir / ("." + target.stem().string() + k_marker + own_tag() + target.extension().string()))
        .string();
}

void
register_temporary(const std::string& path)
{
    if (path.size() + 1 > k_path_max)
        return;
    std::lock_guard<std::mutex> lock(g_register_mutex);
    for (int k = 0; k < k_slots; ++k)
        if (g_used[k].load() == 0) {
            std::memcpy(g_paths[k], path.c_str(), path.size() + 1);
            g_used[k].store(1);
            return;
        }
}

void
unregister_temporary(const std::string& path)
{
    std::lock_guard<std::mutex> lock(g_register_mutex);
    for (int k = 0; k < k_slots; ++k)
        if (g_used[k].load() == 1 && path == g_paths[k])
            g_used[k].store(0);
}

void
install_temporary_cleanup()
{
    static std::once_flag once;
    std::call_once(once, [] {
        for (int sig : { SIGTERM, SIGINT, SIGHUP }) {
            // A signal ignored at start stays ignored (nohup, background jobs).
            struct sigaction previous { };
            if (::sigaction(sig, nullptr, &previous) == 0 && previous.sa_handler == SIG_IGN)
                continue;
            struct sigaction action { };
            action.sa_handler = remove_temporaries_and_die;
            sigemptyset(&action.sa_mask);
            action.sa_flags = SA_RESETHAND;
            ::sigaction(sig, &action, nullptr);
        }
    });
}

int
remove_stale_temporaries(const std::string& folder)
{
    int removed = 0;
    DIR* dir = ::opendir(folder.empty() ? "." : folder.c_str());
    if (!dir)
        return 0;
    while (const dirent* entry = ::readdir(dir)) {
        const std::string name = entry->d_name;
        const size_t at = name.find(k_marker);
        if (name.empty() || name[0] != '.' || at == std::string::npos)
            continue;
        // ".<stem>.dfxtmp-<pid>-<start><ext>"
        const char* p = name.c_str() + at + sizeof(k_marker) - 1;
        char* end = nullptr;
        const long pid = std::strtol(p, &end, 10);
        if (end == p || *end != '-' || pid <= 0)
            continue;
        const char* s = end + 1;
        const long long start = std::strtoll(s, &end, 10);
        if (end == s)
            continue;
        const std::string running = process_start_time(pid);
        if (!running.empty() && running == std::to_string(start))
            continue; // its writer is still running
        const std::string path = (fs::path(folder.empty() ? "." : folder) / name).string();
        struct stat st { };
        if (::lstat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::unlink(path.c_str()) == 0)
            ++removed;
    }
    ::closedir(dir);
    return removed;
}

bool
rename_no_replace(const std::string& from, const std::string& to, bool* existed, std::string* error)
{
    if (existed)
        *existed = false;
    if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0)
        return true;
    int err = errno;
    if (err == EINVAL || err == ENOSYS || err == ENOTSUP) {
        // No RENAME_NOREPLACE on this file system: link() fails on an existing name.
        if (::link(from.c_str(), to.c_str()) == 0) {
            ::unlink(from.c_str());
            return true;
        }
        err = errno;
    }
    if (err == EEXIST && existed)
        *existed = true;
    if (error)
        *error = std::strerror(err);
    return false;
}

std::string
OutputCommit::stage(const std::string& target, bool no_clobber)
{
    const std::string key = fs::absolute(target).lexically_normal().string();
    for (auto it = m_staged.begin(); it != m_staged.end(); ++it)
        if (it->key == key) {
            ::unlink(it->temporary.c_str());
            unregister_temporary(it->temporary);
            m_staged.erase(it);
            break;
        }
    Staged s;
    s.target = target;
    s.key = key;
    s.no_clobber = no_clobber;
    // Two -o of one command to names that differ only by folder spelling share
    // a key above; distinct targets in one folder get distinct temporaries
    // because the target's name is part of the temporary's.
    s.temporary = temporary_path_for(target);
    register_temporary(s.temporary);
    m_staged.push_back(s);
    return s.temporary;
}

std::string
OutputCommit::staged_temporary(const std::string& target) const
{
    const std::string key = fs::absolute(target).lexically_normal().string();
    for (const Staged& s : m_staged)
        if (s.key == key)
            return s.temporary;
    return "";
}

bool
OutputCommit::commit(std::vector<std::string>& warnings, std::string* error)
{
    bool ok = true;
    size_t k = 0;
    for (; k < m_staged.size() && ok; ++k) {
        const Staged& s = m_staged[k];
        std::string why;
        if (s.no_clobber) {
            bool existed = false;
            if (!rename_no_replace(s.temporary, s.target, &existed, &why)) {
                ::unlink(s.temporary.c_str());
                if (existed) {
                    warnings.push_back(s.target + " already exists, not overwriting.");
                } else {
                    ok = false;
                    if (error)
                        *error = "cannot write '" + s.target + "': " + why;
                }
            }
        } else if (::rename(s.temporary.c_str(), s.target.c_str()) != 0) {
            const int err = errno;
            ::unlink(s.temporary.c_str());
            ok = false;
            if (error)
                *error = "cannot write '" + s.target + "': " + std::strerror(err);
        }
        unregister_temporary(s.temporary);
    }
    m_staged.erase(m_staged.begin(), m_staged.begin() + std::ptrdiff_t(k));
    abort();
    return ok;
}

void
OutputCommit::abort()
{
    for (const Staged& s : m_staged) {
        ::unlink(s.temporary.c_str());
        unregister_temporary(s.temporary);
    }
    m_staged.clear();
}

} // namespace dfx
