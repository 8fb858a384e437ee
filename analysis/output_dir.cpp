// Whole-folder output: files go to a staging folder beside the final one, which one rename puts in place,
// so a failed or interrupted run never leaves half-written files or a mix of two runs.
#include "output_dir.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <system_error>
#include <thread>

#include "sim/common.h"

namespace fs = std::filesystem;

namespace tessera {

namespace {

// Staging folders of the live OutputDirs, for the interrupt thread.
std::mutex& staging_mutex() {
  static std::mutex m;
  return m;
}
std::vector<std::string>& staging_folders() {
  static std::vector<std::string> v;
  return v;
}
void register_staging(const std::string& s) {
  std::lock_guard<std::mutex> lock(staging_mutex());
  staging_folders().push_back(s);
}
void unregister_staging(const std::string& s) {
  std::lock_guard<std::mutex> lock(staging_mutex());
  auto& v = staging_folders();
  v.erase(std::remove(v.begin(), v.end(), s), v.end());
}

bool looks_like_output(const fs::path& dir) {
  std::error_code ec;
  if (fs::is_empty(dir, ec)) return true;
  return fs::exists(dir / "stats.json", ec) || fs::exists(dir / "config.json", ec);
}

}  // namespace

OutputDir::OutputDir(std::string dir) : dir_(std::move(dir)) {
  std::error_code ec;
  fs::path final_dir = fs::absolute(fs::path(dir_), ec);
  if (!final_dir.has_filename()) final_dir = final_dir.parent_path();  // "out/" names "out"
  if (fs::exists(final_dir, ec)) {
    if (!fs::is_directory(final_dir, ec)) throw InputError("--out '" + dir_ + "' exists and is not a folder");
    if (!looks_like_output(final_dir))
      throw InputError("--out '" + dir_ + "' is a folder that is not empty and holds no stats.json or config.json: "
                       "not replaced (choose a new or empty folder)");
  }
  for (fs::path p = final_dir.parent_path(); !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    created_.push_back(p.string());
    if (p == p.parent_path()) break;
  }
  fs::create_directories(final_dir.parent_path(), ec);
  // The pid keeps concurrent runs into the same folder apart; a dot keeps the folder out of listings.
  staging_ = (final_dir.parent_path() / ("." + final_dir.filename().string() + ".tmp-" + std::to_string(::getpid()))).string();
  fs::remove_all(staging_, ec);  // a leftover of a killed run with the same pid
  fs::create_directories(staging_, ec);
  if (ec || !fs::is_directory(staging_))
    throw InputError("cannot create output directory '" + dir_ + "'" + (ec ? ": " + ec.message() : ""));
  register_staging(staging_);
}

OutputDir::~OutputDir() {
  if (committed_) return;
  // Never throw from here.
  std::error_code ec;
  fs::remove_all(staging_, ec);
  unregister_staging(staging_);
  // fs::remove deletes a folder only when empty: folders holding anything are kept.
  for (const std::string& d : created_)
    if (fs::is_directory(d, ec) && fs::is_empty(d, ec)) fs::remove(d, ec);
}

std::string OutputDir::file(const std::string& relative) {
  const fs::path rel(relative);
  if (relative.empty() || rel.is_absolute())
    throw InputError("output file '" + relative + "' must be a relative path inside '" + dir_ + "'");
  for (const auto& part : rel)
    if (part == "..") throw InputError("output file '" + relative + "' must stay inside '" + dir_ + "'");
  const fs::path p = fs::path(staging_) / rel;
  std::error_code ec;
  fs::create_directories(p.parent_path(), ec);
  if (ec) throw InputError("cannot create folder '" + p.parent_path().string() + "': " + ec.message());
  return p.string();
}

void OutputDir::write_text(const std::string& relative, const std::string& text) {
  const std::string path = file(relative);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw InputError("cannot write '" + path + "'");
}

void OutputDir::commit() {
  std::error_code ec;
  fs::path final_dir = fs::absolute(fs::path(dir_), ec);
  if (!final_dir.has_filename()) final_dir = final_dir.parent_path();
  if (fs::exists(final_dir, ec)) {
    // One atomic swap: the folder is always either the old run's or the new one's. The old contents end
    // up under the staging name and are deleted.
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, final_dir.c_str(), RENAME_EXCHANGE) != 0)
      throw InputError("cannot replace '" + dir_ + "': " + std::error_code(errno, std::generic_category()).message());
    fs::remove_all(staging_, ec);
  } else {
    fs::rename(staging_, final_dir, ec);
    if (ec) throw InputError("cannot move '" + staging_ + "' to '" + dir_ + "': " + ec.message());
  }
  unregister_staging(staging_);
  committed_ = true;
}

void install_interrupt_cleanup() {
  static std::once_flag once;
  std::call_once(once, [] {
    sigset_t set;
    sigemptyset(&set);
    for (int sig : {SIGINT, SIGTERM}) {
      // A signal the caller ignores (a background job's SIGINT) stays ignored.
      struct sigaction old {};
      if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
      sigaddset(&set, sig);
    }
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    std::thread([set] {
      int sig = 0;
      if (sigwait(&set, &sig) != 0) return;
      {
        std::lock_guard<std::mutex> lock(staging_mutex());
        for (const std::string& s : staging_folders()) {
          std::error_code ec;
          fs::remove_all(s, ec);
        }
      }
      // End as the signal would have: default action, unblocked, raised again.
      ::signal(sig, SIG_DFL);
      sigset_t one;
      sigemptyset(&one);
      sigaddset(&one, sig);
      pthread_sigmask(SIG_UNBLOCK, &one, nullptr);
      ::raise(sig);
      ::_exit(128 + sig);
    }).detach();
  });
}

}  // namespace tessera
