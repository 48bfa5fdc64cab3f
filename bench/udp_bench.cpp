// Timing of the udp backend (docs/performance.md, "UDP backend timing"; docs/protocol.md).
//
//   build/release/bench/udp_bench                                        # codec, lock-step cycles, 60 s runs
//   SOFTANKLE_BENCH_SECONDS=10 build/release/bench/udp_bench             # shorter real-time runs
//   build/release/bench/udp_bench --benchmark_filter='Codec|Lockstep'    # the cost of the pieces only
//
// BM_Codec_*: encode / decode of one frame, and the CRC-32 of a measurement frame.
// BM_LockstepCycle_*: one client read + write and one box tick on this thread, over a real socket on 127.0.0.1
//   (Udp), against the same read + write of the in-process simulated robot (Sim): the cost of the socket.
// BM_LoopTiming_Udp*: a real-time run of the whole cycle (read -> ABS-SMC -> supervisor -> write -> log ring) on
//   the udp backend, the box (SimServer, the simulated robot) serving in real time on its own thread; the same
//   counters as runtime_bench's BM_LoopTiming (period jitter, wake-up latency, overruns) plus the link's: stale
//   reads, lost / reordered / late frames, the age of the samples in periods (command echo) and in time (from the
//   box making a frame to the read that took it: transit + wait for the read; same host, CLOCK_MONOTONIC).
//   Clean: no impairment; Impaired: 1 % loss, 1 % reordering. The box's thread asks for SCHED_FIFO 79, the loop's
//   for 80 (as `serve-sim` and `run` do by default).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "softankle/control/trajectory.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/runtime/log_ring.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/protocol.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/runtime/sim_server.hpp"
#include "softankle/runtime/udp_backend.hpp"

#include "runtime_workload.hpp"

using namespace softankle;

namespace {

using bench::bench_controller;
using bench::bench_seconds;
using bench::bench_trajectory;
sim::RunSetup bench_setup() { return bench::bench_setup("udp-bench"); }

void us_counter(benchmark::State& st, const char* name, double seconds) {
  st.counters[name] = benchmark::Counter(seconds * 1e6);
}

runtime::Frame measurement_frame() {
  runtime::Frame f;
  f.type = runtime::FrameType::kMeasurement;
  f.sequence = 12345;
  f.timestamp_ns = 987654321;
  f.measurement.sample.t_s = 1.234;
  f.measurement.sample.angles_rad = Vec2(0.1, -0.05);
  f.measurement.sample.pressure_pa = Vec3(2e5, 1.8e5, 2.2e5);
  f.measurement.sample.supply_pa = 6e5;
  f.measurement.command_echo = 12344;
  f.session = 0x5E5510Dull;
  return f;
}

runtime::Frame command_frame() {
  runtime::Frame f;
  f.type = runtime::FrameType::kCommand;
  f.sequence = 12345;
  f.timestamp_ns = 987654321;
  f.session = 0x5E5510Dull;
  f.command.voltage_v = Vec3(1.5, 1.7, 1.2);
  return f;
}

const runtime::LinkKey& bench_key() {
  static const runtime::LinkKey key([] {
    std::array<std::uint8_t, runtime::LinkKey::kKeySize> k{};
    for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(0x40 + i);
    return k;
  }());
  return key;
}

}  // namespace

// ---- codec ------------------------------------------------------------------------------------------------------

static void BM_Codec_Encode(benchmark::State& st, runtime::Frame f) {
  std::array<std::uint8_t, runtime::kMaxFrameSize> buf{};
  std::size_t n = 0;
  for (auto _ : st) {
    ++f.sequence;
    benchmark::DoNotOptimize(runtime::encode_frame(f, buf, &n));
    benchmark::DoNotOptimize(buf.data());
  }
}
BENCHMARK_CAPTURE(BM_Codec_Encode, Measurement, measurement_frame());
BENCHMARK_CAPTURE(BM_Codec_Encode, Command, command_frame());

static void BM_Codec_Decode(benchmark::State& st, runtime::Frame f) {
  std::array<std::uint8_t, runtime::kMaxFrameSize> buf{};
  std::size_t n = 0;
  runtime::encode_frame(f, buf, &n);
  runtime::Frame out;
  for (auto _ : st) {
    benchmark::DoNotOptimize(runtime::decode_frame(std::span<const std::uint8_t>(buf.data(), n), &out));
    benchmark::DoNotOptimize(&out);
  }
}
BENCHMARK_CAPTURE(BM_Codec_Decode, Measurement, measurement_frame());
BENCHMARK_CAPTURE(BM_Codec_Decode, Command, command_frame());

// With the link's key: the HMAC-SHA256 tag made (encode) and checked (decode).
static void BM_Codec_EncodeKeyed(benchmark::State& st, runtime::Frame f) {
  std::array<std::uint8_t, runtime::kMaxFrameSize> buf{};
  std::size_t n = 0;
  for (auto _ : st) {
    ++f.sequence;
    benchmark::DoNotOptimize(runtime::encode_frame(f, buf, &n, &bench_key()));
    benchmark::DoNotOptimize(buf.data());
  }
}
BENCHMARK_CAPTURE(BM_Codec_EncodeKeyed, Measurement, measurement_frame());
BENCHMARK_CAPTURE(BM_Codec_EncodeKeyed, Command, command_frame());

static void BM_Codec_DecodeKeyed(benchmark::State& st, runtime::Frame f) {
  std::array<std::uint8_t, runtime::kMaxFrameSize> buf{};
  std::size_t n = 0;
  runtime::encode_frame(f, buf, &n, &bench_key());
  runtime::Frame out;
  for (auto _ : st) {
    benchmark::DoNotOptimize(runtime::decode_frame(std::span<const std::uint8_t>(buf.data(), n), &out, &bench_key()));
    benchmark::DoNotOptimize(&out);
  }
}
BENCHMARK_CAPTURE(BM_Codec_DecodeKeyed, Measurement, measurement_frame());
BENCHMARK_CAPTURE(BM_Codec_DecodeKeyed, Command, command_frame());

static void BM_Codec_Crc32(benchmark::State& st) {
  std::array<std::uint8_t, runtime::kMaxFrameSize - runtime::kFrameCrcSize> buf{};
  for (std::size_t i = 0; i < buf.size(); ++i) buf[i] = static_cast<std::uint8_t>(i * 31);
  for (auto _ : st) {
    benchmark::DoNotOptimize(runtime::crc32(buf));
    benchmark::ClobberMemory();
  }
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations()) * static_cast<std::int64_t>(buf.size()));
}
BENCHMARK(BM_Codec_Crc32);

// ---- lock step: the cost of the socket ---------------------------------------------------------------------------

static void BM_LockstepCycle_Udp(benchmark::State& st) {
  const sim::RunSetup setup = bench_setup();
  runtime::SimServer server(setup, {});
  std::string err;
  if (!server.open(&err)) {
    st.SkipWithError(err.c_str());
    return;
  }
  runtime::UdpBackendOptions o;
  o.endpoint.port = server.port();
  o.period_s = setup.truth.integrator.control_period_s;
  o.hello_interval_s = 1.0;
  runtime::UdpBackend client(o);
  std::thread t([&] { server.wait_for_client(5.0); });
  const bool ok = client.configure();
  t.join();
  server.tick();
  if (!ok || !client.activate()) {
    st.SkipWithError(client.error());
    return;
  }
  Measurements m;
  const ValveCommand cmd{Vec3(1.5, 1.5, 1.5), false};
  for (auto _ : st) {
    client.read(&m);
    client.write(cmd);
    server.receive_for(o.period_s);
    server.tick();
  }
  st.counters["stale_reads"] = static_cast<double>(client.health().stale_reads);
}
BENCHMARK(BM_LockstepCycle_Udp)->Unit(benchmark::kMicrosecond);

static void BM_LockstepCycle_Sim(benchmark::State& st) {
  runtime::SimulatedClock clock;
  runtime::SimBackend hw(bench_setup(), clock);
  hw.configure();
  hw.activate();
  Measurements m;
  const ValveCommand cmd{Vec3(1.5, 1.5, 1.5), false};
  const std::int64_t period = runtime::period_ns(hw.period_s());
  for (auto _ : st) {
    clock.sleep_until_ns(clock.now_ns() + period);
    hw.read(&m);
    hw.write(cmd);
  }
}
BENCHMARK(BM_LockstepCycle_Sim)->Unit(benchmark::kMicrosecond);

// ---- real time --------------------------------------------------------------------------------------------------

static void BM_LoopTiming_Udp(benchmark::State& st, const runtime::LinkImpairment& impairment) {
  const double seconds = bench_seconds();
  const sim::RunSetup setup = bench_setup();
  const control::Trajectory traj = bench_trajectory();
  for (auto _ : st) {
    runtime::SimServerOptions so;
    so.impairment = impairment;
    so.duration_s = seconds + 30.0;
    runtime::SimServer server(setup, so);
    std::string err;
    if (!server.open(&err)) {
      st.SkipWithError(err.c_str());
      return;
    }
    // The box gets a real-time priority too (just below the loop's): on the same 2 cores, a box thread that waits
    // behind a compiler would starve the loop of samples, which no real I/O box does.
    std::thread box([&] {
      const runtime::RealtimeSetup brt = runtime::enable_realtime(false, 79);
      server.serve();
      if (brt.fifo) runtime::restore_normal_scheduling();
    });

    std::string label;
    auto controller = bench_controller(setup, &label);
    runtime::UdpBackendOptions o;
    o.endpoint.port = server.port();
    o.period_s = setup.truth.integrator.control_period_s;
    runtime::UdpBackend hw(o);
    const runtime::SupervisorConfig safety(setup.nominal, setup.subject->rom);
    runtime::LogRing ring(8192);
    const std::string log_path = (std::filesystem::temp_directory_path() / "softankle_udp_bench.csv").string();
    runtime::CsvRecordFile file(log_path);
    runtime::LogWriter writer(ring, file);
    runtime::RingSink sink(ring);
    runtime::MonotonicClock clock;
    runtime::LoopConfig cfg;
    cfg.duration_s = seconds;
    cfg.collect_timing = true;
    cfg.after_fault_s = -1.0;  // keep timing a vented loop rather than stop early
    cfg.geometry = setup.nominal.geometry;
    runtime::Loop loop(cfg, clock, hw, *controller, safety, &traj, &sink);
    if (!loop.prepare(&err)) {
      server.request_stop();
      box.join();
      st.SkipWithError(err.c_str());
      return;
    }
    writer.start();
    const runtime::RealtimeSetup rt = runtime::enable_realtime(true, 80);
    loop.run();
    if (rt.fifo) runtime::restore_normal_scheduling();
    writer.stop();
    hw.shutdown();
    server.request_stop();
    box.join();
    std::filesystem::remove(log_path);

    const auto& s = loop.stats();
    const auto& jit = loop.jitter_histogram();
    const auto& lat = loop.latency_histogram();
    const auto& age = hw.sample_age_histogram();
    const runtime::UdpLinkStats& l = hw.link();
    const runtime::SimServerStats b = server.stats();
    us_counter(st, "jitter_p50_us", jit.quantile(0.5));
    us_counter(st, "jitter_p99_us", jit.quantile(0.99));
    us_counter(st, "jitter_p999_us", jit.quantile(0.999));
    us_counter(st, "jitter_max_us", jit.max_s());
    us_counter(st, "latency_p50_us", lat.quantile(0.5));
    us_counter(st, "latency_p99_us", lat.quantile(0.99));
    us_counter(st, "latency_p999_us", lat.quantile(0.999));
    us_counter(st, "latency_max_us", lat.max_s());
    us_counter(st, "work_max_us", s.max_work_s);
    us_counter(st, "sample_age_p50_us", age.quantile(0.5));
    us_counter(st, "sample_age_p99_us", age.quantile(0.99));
    us_counter(st, "sample_age_p999_us", age.quantile(0.999));
    us_counter(st, "sample_age_max_us", age.max_s());
    st.counters["cycles"] = static_cast<double>(s.cycles);
    st.counters["overruns"] = static_cast<double>(s.overruns);
    st.counters["missed"] = static_cast<double>(s.missed_deadlines);
    st.counters["stale_reads"] = static_cast<double>(s.stale_reads);
    st.counters["box_dropped"] = static_cast<double>(b.dropped);
    st.counters["box_late_ticks"] = static_cast<double>(b.late_ticks);
    st.counters["box_reordered"] = static_cast<double>(b.reordered);
    st.counters["lost"] = static_cast<double>(l.lost);
    st.counters["reordered"] = static_cast<double>(l.reordered);
    st.counters["late"] = static_cast<double>(l.late);
    st.counters["superseded"] = static_cast<double>(l.superseded);
    st.counters["max_age"] = static_cast<double>(l.max_age_cycles);
    st.counters["faults"] = static_cast<double>(s.faults);
    st.counters["fifo"] = rt.fifo ? 1.0 : 0.0;
    st.SetLabel(label + ", " + std::to_string(static_cast<int>(seconds)) + " s at 1 kHz" +
                (s.faults > 0 ? ", fault: " + std::string(loop.supervisor().fault_text()) : ""));
  }
}
BENCHMARK_CAPTURE(BM_LoopTiming_Udp, Clean, runtime::LinkImpairment{})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_LoopTiming_Udp, Impaired, runtime::LinkImpairment{0.01, 0, 0.01, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
