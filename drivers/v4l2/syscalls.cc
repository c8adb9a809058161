// The kernel behind the V4L2 seam.

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>

#include "duet/drivers/v4l2.h"

namespace duet::v4l2 {
namespace {

class KernelSyscalls final : public Syscalls {
 public:
  int Open(const std::string& path, int flags) override {
    const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
    return fd >= 0 ? fd : -errno;
  }
  void Close(int fd) override { ::close(fd); }
  int Ioctl(int fd, unsigned long request, void* arg) override {
    int rc;
    do {
      rc = ::ioctl(fd, request, arg);
    } while (rc < 0 && errno == EINTR);
    return rc < 0 ? -errno : 0;
  }
  void* Mmap(size_t length, int fd, int64_t offset) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, static_cast<off_t>(offset));
    return p == MAP_FAILED ? nullptr : p;
  }
  void Munmap(void* addr, size_t length) override { ::munmap(addr, length); }
  int Poll(int fd, int timeout_ms) override {
    pollfd p{fd, POLLIN | POLLPRI, 0};
    const int rc = ::poll(&p, 1, timeout_ms);
    if (rc < 0) return errno == EINTR ? 0 : -errno;
    return rc;
  }
};

}  // namespace

Syscalls* SystemSyscalls() {
  static KernelSyscalls* sys = new KernelSyscalls;
  return sys;
}

}  // namespace duet::v4l2
