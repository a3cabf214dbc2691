# Post-processes the C++ headers lcm-gen wrote (cmake -P, from lcmtypes/CMakeLists.txt) so that
# no received byte can make a decoder allocate or throw (issue 24; CONVENTIONS.md): lcm-gen
# 1.3.1 resizes a vector to the count a message declares before it checks the buffer (a count
# of -1 throws std::length_error, 2^31-1 allocates gigabytes), and a string length of 0 or less
# reaches std::string::assign(p, len - 1). Every array count is bounded by the bytes left
# (each element takes at least one), every string length must be >= 1 (its NUL) and fit.
# Fails the build when a header has a decoder site this script does not recognise.
#   cmake -DDIR=<cpp header dir> -P harden_decoders.cmake
file(GLOB headers ${DIR}/lane/*.hpp)
foreach(h ${headers})
  file(READ ${h} s)
  string(FIND "${s}" "lane: bounded" done)
  if(NOT done EQUAL -1)
    continue()
  endif()
  string(REGEX MATCHALL "\\.resize\\(" resizes "${s}")
  # A string element takes at least 5 bytes on the wire (its int32 length and its NUL) and 32 in
  # memory: its count is bounded by the bytes left / 5, so that a decoder never holds more than
  # ~6.4x the message (issue 48; by the bytes left alone it was 32x).
  string(REGEX MATCHALL "std::vector< std::string > [A-Za-z0-9_]+ *;" decls "${s}")
  string(REGEX REPLACE "std::vector< std::string > ([A-Za-z0-9_]+) *;" "\\1" string_arrays "${decls}")
  foreach(m ${string_arrays})
    string(REGEX REPLACE
      "([ \t]*)this->${m}\\.resize\\(this->([A-Za-z0-9_]+)\\);"
      "\\1if (this->\\2 < 0 || int64_t(this->\\2) > int64_t(maxlen - pos) / 5) return -1;  // lane: bounded\n\\1this->${m}.resize(size_t(this->\\2));"
      s "${s}")
  endforeach()
  string(REGEX MATCHALL "_len_* > maxlen - pos\\)" strings "${s}")
  string(REGEX REPLACE
    "([ \t]*)this->([A-Za-z0-9_]+)\\.resize\\(this->([A-Za-z0-9_]+)\\);"
    "\\1if (this->\\3 < 0 || int64_t(this->\\3) > int64_t(maxlen - pos)) return -1;  // lane: bounded\n\\1this->\\2.resize(this->\\3);"
    s "${s}")
  string(REGEX REPLACE
    "if\\((__[A-Za-z0-9_]+) > maxlen - pos\\) return -1;"
    "if(\\1 < 1 || \\1 > maxlen - pos) return -1;  // lane: bounded"
    s "${s}")
  string(REGEX MATCHALL "lane: bounded" patched "${s}")
  list(LENGTH resizes n_resize)
  list(LENGTH strings n_string)
  list(LENGTH patched n_patched)
  math(EXPR want "${n_resize} + ${n_string}")
  if(NOT n_patched EQUAL want)
    message(FATAL_ERROR "harden_decoders: ${h}: ${n_patched} of ${want} decoder sites bounded; lcm-gen's output changed?")
  endif()
  file(WRITE ${h} "${s}")
endforeach()
