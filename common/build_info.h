// This build's identity: workers and learners of different builds refuse each other.
#pragma once

namespace macmappo::common {

// "macmappo-VERSION commit GIT_COMMIT[+dirty] wire SCHEMA_HASH": the git commit the binary was
// built from (+dirty when tracked files had uncommitted changes) and a hash of proto/*.proto.
// Generated at build time (cmake/build_info.cmake). Thread-safe; never fails.
const char* BuildVersion();

}  // namespace macmappo::common
