add_subdirectory(env)
add_subdirectory(macro)
add_subdirectory(cli)
add_subdirectory(worker)
