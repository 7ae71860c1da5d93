#include "pg_cluster.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <thread>

extern char** environ;

namespace flashmat::test {
namespace {

std::string bin_dir() {
  const char* env = std::getenv("FLASHMAT_PG_BIN");
  return env && *env ? env : "/usr/lib/postgresql/15/bin";
}

std::string bin(const std::string& name) { return bin_dir() + "/" + name; }

bool executable(const std::string& path) { return access(path.c_str(), X_OK) == 0; }

std::string runuser_path() {
  for (const char* p : {"/usr/sbin/runuser", "/sbin/runuser", "/usr/bin/runuser"})
    if (executable(p)) return p;
  return "";
}

bool as_root() { return geteuid() == 0; }

// A port nobody listens on right now: bind port 0, read it back, close. Another process may
// take it before the server binds it; start_on retries with a fresh one.
int free_port() {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error("socket failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof addr;
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    close(fd);
    throw std::runtime_error("could not find a free port");
  }
  close(fd);
  return ntohs(addr.sin_port);
}

// A value for postgresql.conf, single-quoted.
std::string conf_quote(const std::string& v) {
  std::string out = "'";
  for (char ch : v) out += ch == '\'' ? std::string("''") : std::string(1, ch);
  return out + "'";
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

}  // namespace

bool PgCluster::available() {
  for (const char* tool : {"initdb", "pg_ctl", "postgres", "psql", "createdb"})
    if (!executable(bin(tool))) return false;
  return !as_root() || (getpwnam("postgres") && !runuser_path().empty());
}

std::string PgCluster::unavailable_reason() {
  std::string missing;
  for (const char* tool : {"initdb", "pg_ctl", "postgres", "psql", "createdb"})
    if (!executable(bin(tool))) missing += " " + bin(tool);
  if (as_root() && !getpwnam("postgres")) missing += " (the postgres user, to run it under root)";
  if (as_root() && runuser_path().empty()) missing += " runuser";
  return "PostgreSQL 15 is not installed (missing:" + missing +
         "); deploy/install-deps.sh installs it, or set FLASHMAT_PG_BIN";
}

PgCluster::PgCluster() : data_(dir_ / "data") {
  if (!available()) throw std::runtime_error(unavailable_reason());
  if (as_root()) {
    // The server's user must own its folder; root can still read and delete everything.
    passwd* pw = getpwnam("postgres");
    if (chown(dir_.path().c_str(), pw->pw_uid, pw->pw_gid) != 0)
      throw std::runtime_error("could not hand " + dir_.path().string() + " to postgres");
  }
  auto init =
      tool("initdb",
           {"-D", data_, "-U", "flashmat", "-A", "trust", "-E", "UTF8", "--no-locale", "--no-sync"},
           true);
  if (init.code != 0) throw std::runtime_error("initdb failed:\n" + init.output());
  // A taken port fails the start; a few fresh ones, then give up.
  for (int attempt = 0;; ++attempt) {
    try {
      start_on(free_port());
      break;
    } catch (const std::runtime_error&) {
      if (attempt == 2) throw;
    }
  }
  auto created =
      tool("createdb",
           {"-h", "127.0.0.1", "-p", std::to_string(port_), "-U", "flashmat", "flashmat"}, false);
  if (created.code != 0) {
    // No destructor runs for a constructor that throws: stop the server here.
    std::string output = created.output();
    try {
      stop(Shutdown::kImmediate);
    } catch (const std::exception&) {
    }
    throw std::runtime_error("createdb failed:\n" + output);
  }
}

PgCluster::~PgCluster() {
  // Immediate: nothing to keep, and it cannot hang on a session that will not end.
  try {
    stop(Shutdown::kImmediate);
    return;
  } catch (const std::exception&) {
  }
  // pg_ctl failed: kill the postmaster itself (the first line of postmaster.pid) and wait,
  // bounded, for it to go before the folder is deleted.
  std::ifstream pid_file(data_ + "/postmaster.pid");
  pid_t pid = 0;
  if (pid_file >> pid && pid > 0) {
    kill(pid, SIGKILL);
    wait_for([&] { return kill(pid, 0) != 0; }, std::chrono::seconds(10));
  }
}

std::string PgCluster::url(const std::string& database) const {
  return "postgresql://flashmat@127.0.0.1:" + std::to_string(port_) + "/" + database;
}

void PgCluster::write_config(int port) {
  // Appended: a later setting overrides an earlier one, so a retry on another port just adds
  // a line.
  std::ofstream conf(data_ + "/postgresql.conf", std::ios::app);
  conf << "\n# flashmat tests\n"
       << "listen_addresses = '127.0.0.1'\n"
       << "port = " << port << "\n"
       << "unix_socket_directories = " << conf_quote(dir_.path().string()) << "\n"
       << "max_connections = 200\n"
       // The tests crash and restart the server, never the machine: what the kernel holds
       // survives either way, so flushing it to the disk only slows them down. Not for
       // production (power loss would lose committed writes).
       << "fsync = off\n";
  if (!conf) throw std::runtime_error("could not write " + data_ + "/postgresql.conf");
}

void PgCluster::start_on(int port) {
  write_config(port);
  port_ = port;
  start();
}

void PgCluster::start() {
  if (running_) return;
  auto r = tool("pg_ctl", {"-D", data_, "-l", dir_ / "postgres.log", "-w", "-t", "60", "start"},
                true, std::chrono::seconds(70));
  if (r.code != 0)
    throw std::runtime_error("pg_ctl start failed:\n" + r.output() + "\nserver log:\n" + log());
  running_ = true;
}

void PgCluster::stop(Shutdown mode) {
  if (!running_) return;
  auto r = tool(
      "pg_ctl",
      {"-D", data_, "-m", mode == Shutdown::kFast ? "fast" : "immediate", "-w", "-t", "60", "stop"},
      true, std::chrono::seconds(70));
  if (r.code != 0)
    throw std::runtime_error("pg_ctl stop failed:\n" + r.output() + "\nserver log:\n" + log());
  running_ = false;
}

std::string PgCluster::psql(const std::string& sql, const std::string& database) const {
  auto r = tool("psql",
                {"-X", "-q", "-A", "-t", "-v", "ON_ERROR_STOP=1", "-d", url(database), "-c", sql},
                false);
  if (r.code != 0) throw std::runtime_error("psql failed on " + sql + ":\n" + r.output());
  return trim(r.out);
}

std::string PgCluster::log() const { return read_file(dir_ / "postgres.log"); }

PgCluster::ToolResult PgCluster::tool(const std::string& name, std::vector<std::string> args,
                                      bool as_server_user, std::chrono::seconds limit) const {
  static std::atomic<int> counter{0};
  std::string tag = "tool-" + std::to_string(++counter);
  std::string out_path = dir_ / (tag + ".out"), err_path = dir_ / (tag + ".err");
  std::vector<std::string> argv;
  if (as_server_user && as_root()) argv = {runuser_path(), "-u", "postgres", "--"};
  argv.push_back(bin(name));
  argv.insert(argv.end(), args.begin(), args.end());

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  // The cluster's folder as the working directory: the postgres user may not be allowed into
  // the caller's, and initdb and pg_ctl fail when they cannot read it.
  posix_spawn_file_actions_addchdir_np(&actions, dir_.path().c_str());
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  // Its own process group, so a timeout kills runuser and the tool under it together.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  std::vector<char*> cargs;
  for (auto& a : argv) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  pid_t pid = -1;
  int rc = posix_spawn(&pid, cargs[0], &actions, &attr, cargs.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) throw std::runtime_error("posix_spawn failed for " + argv[0]);

  ToolResult result;
  int status = 0;
  bool exited = wait_for([&] { return waitpid(pid, &status, WNOHANG) == pid; }, limit);
  if (!exited) {
    kill(-pid, SIGKILL);
    waitpid(pid, &status, 0);
  } else if (WIFEXITED(status)) {
    result.code = WEXITSTATUS(status);
  } else {
    result.code = 128 + WTERMSIG(status);
  }
  result.out = read_file(out_path);
  result.err = read_file(err_path);
  std::remove(out_path.c_str());
  std::remove(err_path.c_str());
  if (!exited) result.err += "\n(killed after " + std::to_string(limit.count()) + " s)";
  return result;
}

}  // namespace flashmat::test
