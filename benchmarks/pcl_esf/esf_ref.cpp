// Reference ESF from PCL for Eva's tests and benchmark: prints PCL's 640 ESF values of a
// PCD cloud (NaN points removed), then how long one ESFEstimation::compute took (wall
// clock on stdout; CPU time of the process on stderr, which a busy machine inflates less).
// Build: g++ -O2 -std=c++17 esf_ref.cpp -o esf_ref $(pkg-config --cflags --libs pcl_features pcl_io)
// Usage: esf_ref CLOUD.pcd [REPEATS [reseed]]   (prints one line of 640 floats per repeat,
// then "ms <mean>"; "cpu_ms <mean>" goes to stderr; "reseed" waits a second between repeats)
#include <pcl/features/esf.h>
#include <pcl/filters/filter.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <thread>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CLOUD.pcd [REPEATS [reseed]]\n", argv[0]);
    return 2;
  }
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 1;
  pcl::PointCloud<pcl::PointXYZ>::Ptr raw(new pcl::PointCloud<pcl::PointXYZ>);
  if (pcl::io::loadPCDFile(argv[1], *raw) != 0) return 1;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::Indices kept;
  raw->is_dense = false;
  pcl::removeNaNFromPointCloud(*raw, *cloud, kept);
  double total_ms = 0.0;
  double total_cpu_ms = 0.0;
  for (int r = 0; r < repeats; ++r) {
    // PCL reseeds rand() from time(nullptr): wait for the next second so runs differ
    if (r > 0 && argc > 3) std::this_thread::sleep_for(std::chrono::milliseconds(1001));
    pcl::ESFEstimation<pcl::PointXYZ, pcl::ESFSignature640> estimation;
    estimation.setInputCloud(cloud);
    pcl::PointCloud<pcl::ESFSignature640> out;
    const std::clock_t c0 = std::clock();
    const auto t0 = std::chrono::steady_clock::now();
    estimation.compute(out);
    const auto t1 = std::chrono::steady_clock::now();
    const std::clock_t c1 = std::clock();
    total_ms += std::chrono::duration<double, std::milli>(t1 - t0).count();
    total_cpu_ms += 1000.0 * static_cast<double>(c1 - c0) / CLOCKS_PER_SEC;
    for (int i = 0; i < 640; ++i) std::printf(i ? " %.8g" : "%.8g", out[0].histogram[i]);
    std::printf("\n");
  }
  std::printf("ms %.4f\n", total_ms / repeats);
  std::fprintf(stderr, "cpu_ms %.4f\n", total_cpu_ms / repeats);
  return 0;
}
