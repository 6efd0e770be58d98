// The machine's floor for a C++ process (bench/bench_startup.py): exec, the loader, libstdc++'s
// relocations and start-up, one line through iostream, exit. kincal's commands cannot cost less.
#include <iostream>

int main() {
  std::cout << "kincal bench: C++ process floor\n";
  return 0;
}
