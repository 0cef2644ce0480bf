// Sockets and pseudo-terminals for the simulator's endpoints. Errors name the endpoint.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace calbench::simulator {

// A descriptor closed on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd();
  int get() const { return fd_; }
  int release() {
    const int f = fd_;
    fd_ = -1;
    return f;
  }
  explicit operator bool() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

struct Listener {
  Fd fd;
  std::uint16_t port = 0;  // the port actually bound
};

// Listens on host:port (port 0: any free port). `what` names the endpoint in errors.
Listener listen_tcp(const std::string& host, std::uint16_t port, const std::string& what);
Fd accept_client(int listen_fd);  // non-blocking accept; empty Fd when none

struct Pty {
  Fd master;
  Fd slave;                // kept open so that the master never sees a hang-up between clients
  std::string slave_path;  // /dev/pts/N
  std::string link_path;   // the symlink made to it, if one was asked for
};

// A raw pseudo-terminal. With `link_path` (anything but /dev/ptmx) a symlink to the slave is
// made there, replacing an existing symlink (never a regular file or device).
Pty open_pty(const std::optional<std::string>& link_path, const std::string& what);

// Writes everything (blocking briefly if the peer is slow); false when the peer is gone.
bool write_all(int fd, const std::string& bytes);

}  // namespace calbench::simulator
