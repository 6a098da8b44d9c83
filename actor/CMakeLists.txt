add_subdirectory(env)
add_subdirectory(cli)
