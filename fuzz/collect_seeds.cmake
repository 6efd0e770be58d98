# Collects the seed corpora of the fuzz harnesses from the data the repository ships (run by the
# fuzz_seeds target: cmake -DSOURCE_DIR=... -DOUT_DIR=... -P collect_seeds.cmake). Text files
# longer than MAX_TEXT bytes are cut after their last whole line within it (fuzzing wants small
# inputs; the file's header and first rows are what steer the readers).
set(MAX_TEXT 16384)
file(REMOVE_RECURSE ${OUT_DIR})

# seed(<target> <file> <name>): the file, whole or cut, as seed <name> of <target>.
function(seed target file name)
  file(MAKE_DIRECTORY ${OUT_DIR}/${target})
  file(SIZE ${file} size)
  if(size LESS_EQUAL MAX_TEXT OR target STREQUAL "hdf5")
    configure_file(${file} ${OUT_DIR}/${target}/${name} COPYONLY)
    return()
  endif()
  file(READ ${file} head LIMIT ${MAX_TEXT})
  string(SUBSTRING "${head}" 0 ${MAX_TEXT} head)  # LIMIT may read one byte more
  string(FIND "${head}" "\n" last REVERSE)
  math(EXPR keep "${last} + 1")
  string(SUBSTRING "${head}" 0 ${keep} head)
  file(WRITE ${OUT_DIR}/${target}/${name} "${head}")
endfunction()

# The LabVIEW / CSV reader: the real LabVIEW files, the sample recordings and joint-angle tables.
file(GLOB files ${SOURCE_DIR}/tests/data/lvm/*.lvm)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  seed(lvm ${f} ${n})
endforeach()
file(GLOB files ${SOURCE_DIR}/data/samples/*/*.lvm ${SOURCE_DIR}/data/samples/*/*.csv)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  get_filename_component(d ${f} DIRECTORY)
  get_filename_component(d ${d} NAME)
  seed(lvm ${f} ${d}_${n})
endforeach()

# session.json: the sample sessions; the touch file: each sample session's touches as identify
# reads them (the rig point as target, a posture of six joint angles).
file(GLOB files ${SOURCE_DIR}/data/samples/*/session.json)
foreach(f ${files})
  get_filename_component(d ${f} DIRECTORY)
  get_filename_component(d ${d} NAME)
  seed(session ${f} ${d}_session.json)
  file(READ ${f} doc)
  string(JSON count LENGTH "${doc}" touches)
  set(touches "")
  math(EXPR last "${count} - 1")
  foreach(i RANGE ${last})
    string(JSON id GET "${doc}" touches ${i} id)
    string(JSON target GET "${doc}" touches ${i} position_mm)
    string(APPEND touches "{\"id\": \"${id}\", \"target\": ${target}, \"q\": [0.1, -0.2, 0.05, 0.6, 0.0, ${i}e-1]},\n")
  endforeach()
  string(REGEX REPLACE ",\n$" "" touches "${touches}")
  file(WRITE ${OUT_DIR}/touches/${d}_touches.json "{\"touches\": [\n${touches}]}\n")
endforeach()
file(GLOB files ${SOURCE_DIR}/fuzz/seeds/touches/*.json)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  seed(touches ${f} ${n})
endforeach()

# The run config: the shipped configs.
file(GLOB files ${SOURCE_DIR}/configs/*.json)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  seed(config ${f} ${n})
endforeach()

# The HDF5 reader: the golden result files (whole: HDF5 is not cut at lines).
file(GLOB files ${SOURCE_DIR}/tests/golden/*.h5)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  seed(hdf5 ${f} ${n})
endforeach()

# Every target: the inputs that once failed (fuzz/regressions/TARGET/), so each run starts by
# checking them again.
file(GLOB files ${SOURCE_DIR}/fuzz/regressions/*/*)
foreach(f ${files})
  get_filename_component(n ${f} NAME)
  get_filename_component(t ${f} DIRECTORY)
  get_filename_component(t ${t} NAME)
  if(NOT n STREQUAL "README.md")
    seed(${t} ${f} regression_${n})
  endif()
endforeach()
