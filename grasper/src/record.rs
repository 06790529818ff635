//! The inputs of slow grasp steps, kept for replay: the grasper writes the MapSnapshot of a
//! step slower than `[grasper] record_steps_over_ms` to a file, whole and as it read it, so that
//! the same step can run again in a benchmark (`cargo bench -p grasper --bench grasp_replay`)
//! or under a profiler, on the maps where the pipeline's tail comes from.
//!
//! A file is the magic, the message type's name and size, then the message's bytes. It is
//! read back only by a build whose MapSnapshot has the same name and size.

use config::Config;
use iceoryx2::prelude::ZeroCopySend;
use std::io::{Read, Write};
use std::path::Path;
use wire::MapSnapshot;

/// The first bytes of a recorded map.
const MAGIC: &[u8; 8] = b"pcag-map";

/// The message type's name (its versioned iceoryx2 type name).
fn type_name() -> &'static str {
    // SAFETY: the derived implementation returns the attribute's string; calling it has no
    // precondition (the trait marks it unsafe for implementers).
    unsafe { <MapSnapshot as ZeroCopySend>::type_name() }
}

/// The message's bytes.
fn bytes_of(map: &MapSnapshot) -> &[u8] {
    // SAFETY: MapSnapshot is plain numbers with explicit padding (`ZeroValid`): every byte is
    // initialised, and the slice covers exactly the value.
    unsafe {
        std::slice::from_raw_parts(
            (map as *const MapSnapshot).cast::<u8>(),
            std::mem::size_of::<MapSnapshot>(),
        )
    }
}

/// Writes `map` to `path` (replacing it).
pub fn write(path: &Path, map: &MapSnapshot) -> std::io::Result<()> {
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let name = type_name().as_bytes();
    file.write_all(MAGIC)?;
    file.write_all(&(name.len() as u64).to_le_bytes())?;
    file.write_all(name)?;
    file.write_all(&(std::mem::size_of::<MapSnapshot>() as u64).to_le_bytes())?;
    file.write_all(bytes_of(map))?;
    file.into_inner().map_err(|e| e.into_error())?.sync_all()
}

/// Reads a map written by [`write`]; an error says why the file is not one (another format, a
/// build with another MapSnapshot, a short file).
pub fn read(path: &Path) -> Result<Box<MapSnapshot>, String> {
    let fail = |what: String| format!("{}: {what}", path.display());
    let mut file = std::io::BufReader::new(
        std::fs::File::open(path).map_err(|e| fail(format!("cannot open: {e}")))?,
    );
    let mut read_exact = |buf: &mut [u8], what: &str| {
        file.read_exact(buf)
            .map_err(|e| fail(format!("cannot read {what}: {e}")))
    };
    let mut magic = [0u8; 8];
    read_exact(&mut magic, "the magic")?;
    if &magic != MAGIC {
        return Err(fail("not a recorded map (wrong magic)".into()));
    }
    let mut word = [0u8; 8];
    read_exact(&mut word, "the type name's length")?;
    let length = u64::from_le_bytes(word);
    if length > 256 {
        return Err(fail(format!("a type name of {length} bytes")));
    }
    let mut name = vec![0u8; length as usize];
    read_exact(&mut name, "the type name")?;
    if name != type_name().as_bytes() {
        return Err(fail(format!(
            "a map of type {:?}; this build reads {:?}",
            String::from_utf8_lossy(&name),
            type_name()
        )));
    }
    read_exact(&mut word, "the size")?;
    let size = u64::from_le_bytes(word);
    if size != std::mem::size_of::<MapSnapshot>() as u64 {
        return Err(fail(format!(
            "a map of {size} bytes; this build's are {}",
            std::mem::size_of::<MapSnapshot>()
        )));
    }
    // SAFETY: MapSnapshot is `ZeroValid`: all zeros is a value, and so is every other byte
    // pattern of its integers and floats, which the bytes read below overwrite.
    let mut map: Box<MapSnapshot> = unsafe { Box::new_zeroed().assume_init() };
    // SAFETY: as in `bytes_of`, for writing: any bytes make a valid MapSnapshot.
    let bytes = unsafe {
        std::slice::from_raw_parts_mut(
            (map.as_mut() as *mut MapSnapshot).cast::<u8>(),
            std::mem::size_of::<MapSnapshot>(),
        )
    };
    read_exact(bytes, "the map")?;
    let mut rest = [0u8; 1];
    if file.read(&mut rest).map_err(|e| fail(e.to_string()))? != 0 {
        return Err(fail("bytes after the map".into()));
    }
    Ok(map)
}

/// The maps of folder `dir` (its `.map` files) in the order they were recorded: by the numbers
/// in their names (restart, episode, update, sequence), then by name.
pub fn read_dir(dir: &Path) -> Result<Vec<(String, Box<MapSnapshot>)>, String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|entry| entry.ok())
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".map"))
        .collect();
    names.sort_by_key(|name| (numbers_in(name), name.clone()));
    names
        .into_iter()
        .map(|name| read(&dir.join(&name)).map(|map| (name, map)))
        .collect()
}

/// The configuration of the run whose recorded maps are in `dir` (`<run>/hist/grasp-maps`):
/// the run's `config.toml`, two folders up, or the defaults where it has none.
pub fn run_config(dir: &Path) -> Result<Config, String> {
    let path = dir.join("../../config.toml");
    if !path.exists() {
        return Ok(Config::default());
    }
    Config::from_file(&path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The decimal numbers in `name`, in turn.
fn numbers_in(name: &str) -> Vec<u64> {
    name.split(|c: char| !c.is_ascii_digit())
        .filter_map(|digits| digits.parse().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map with every field and some voxels set.
    fn sample() -> Box<MapSnapshot> {
        // SAFETY: MapSnapshot is `ZeroValid`.
        let mut map: Box<MapSnapshot> = unsafe { Box::new_zeroed().assume_init() };
        map.header.episode = 7;
        map.header.seq = 41;
        map.frame_seq = 82;
        map.update_index = 20;
        map.geometry.side = 16;
        map.geometry.voxel_size = 0.00375;
        map.geometry.truncation = 0.015;
        map.geometry.target_max = [0.1, 0.2, 0.3];
        for (b, block) in map.blocks.iter_mut().take(8).enumerate() {
            for (i, v) in block.voxels.iter_mut().enumerate() {
                v.mu = (b * 512 + i) as f32 * 1e-5;
                v.weight = i as f32;
                v.tau2 = 1e-6;
                v.v = -(b as f32);
            }
        }
        map
    }

    #[test]
    fn a_map_comes_back_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.map");
        let map = sample();
        write(&path, &map).unwrap();
        let back = read(&path).unwrap();
        assert!(bytes_of(&map) == bytes_of(&back));
        assert_eq!(back.geometry.side, 16);
    }

    #[test]
    fn a_folder_of_maps_comes_back_in_the_order_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["r0-e2-u9-s9.map", "r0-e10-u1-s1.map", "r0-e2-u10-s10.map"];
        for (k, name) in names.iter().enumerate() {
            let mut map = sample();
            map.update_index = k as u32;
            write(&dir.path().join(name), &map).unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), "not a map").unwrap();
        let maps = read_dir(dir.path()).unwrap();
        let order: Vec<(&str, u32)> = maps
            .iter()
            .map(|(name, map)| (name.as_str(), map.update_index))
            .collect();
        assert_eq!(
            order,
            [
                ("r0-e2-u9-s9.map", 0),
                ("r0-e2-u10-s10.map", 2),
                ("r0-e10-u1-s1.map", 1)
            ]
        );
    }

    #[test]
    fn the_maps_of_a_run_are_evaluated_with_its_configuration() {
        let run = tempfile::tempdir().unwrap();
        let maps = run.path().join("hist/grasp-maps");
        std::fs::create_dir_all(&maps).unwrap();
        assert_eq!(
            run_config(&maps).unwrap().grasper.threads,
            Config::default().grasper.threads
        );
        std::fs::write(run.path().join("config.toml"), "[grasper]\nthreads = 2\n").unwrap();
        assert_eq!(run_config(&maps).unwrap().grasper.threads, 2);
        std::fs::write(
            run.path().join("config.toml"),
            "[grasper]\nthreads = \"x\"\n",
        )
        .unwrap();
        assert!(run_config(&maps).unwrap_err().contains("config.toml"));
    }

    #[test]
    fn files_that_are_not_maps_of_this_build_are_refused_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.map");
        write(&path, &sample()).unwrap();
        let good = std::fs::read(&path).unwrap();
        let header = 8 + 8 + type_name().len() + 8;
        let refused = |bytes: &[u8]| {
            std::fs::write(&path, bytes).unwrap();
            read(&path).expect_err("refused")
        };
        let mut magic = good.clone();
        magic[0] = b'x';
        assert!(refused(&magic).contains("wrong magic"));
        let mut name = good.clone();
        name[16] ^= 1;
        assert!(refused(&name).contains("this build reads"));
        let mut size = good.clone();
        size[header - 8] ^= 1;
        assert!(refused(&size).contains("this build's are"));
        assert!(refused(&good[..good.len() - 1]).contains("cannot read the map"));
        let mut longer = good.clone();
        longer.push(0);
        assert!(refused(&longer).contains("bytes after the map"));
        assert!(read(&dir.path().join("none"))
            .unwrap_err()
            .contains("cannot open"));
    }
}
