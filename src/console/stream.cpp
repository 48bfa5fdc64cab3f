#include "stream.hpp"

#include <chrono>

namespace softankle::console::detail {

void Broadcast::publish(std::string event) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    events_.push_back(std::move(event));
    while (events_.size() > capacity_) {
      events_.pop_front();
      ++first_;
    }
  }
  cv_.notify_all();
}

std::uint64_t Broadcast::read(std::uint64_t* cursor, std::string* out, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto end = [&] { return first_ + events_.size(); };
  cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return closed_ || *cursor < end(); });
  std::uint64_t skipped = 0;
  if (*cursor < first_) {
    skipped = first_ - *cursor;
    *cursor = first_;
  }
  for (; *cursor < end(); ++*cursor) *out += events_[static_cast<std::size_t>(*cursor - first_)];
  return skipped;
}

std::uint64_t Broadcast::next() const {
  std::lock_guard<std::mutex> lock(mu_);
  return first_ + events_.size();
}

void Broadcast::close() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

bool Broadcast::closed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return closed_;
}

}  // namespace softankle::console::detail
