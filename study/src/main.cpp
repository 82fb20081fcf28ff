// The jamix command: see README.md and `jamix --help`.
#include <iostream>

int main() {
  std::cout << "jamix\n";
  return 0;
}
