//! Resident memory stays flat across many world lifetimes. Its own test
//! binary, so no other test allocates in the process while it measures.
use beltgrasp::physics::WorldParams;
use beltgrasp::robot::Panda;
use beltgrasp::scene::ReferenceScene;

#[test]
fn creating_and_dropping_many_worlds_does_not_grow_memory() {
    let panda = Panda::load_default().expect("Panda assets missing: run tools/setup.sh");
    let params = WorldParams::default();
    let cycle = |n: usize| {
        for _ in 0..n {
            let (mut world, scene) = ReferenceScene::new_world(&panda, &params).unwrap();
            scene.hold_ready(&mut world).unwrap();
            world.step().unwrap();
        }
    };
    cycle(200);
    let before = beltgrasp::app::bench::rss_kib();
    cycle(1000);
    let after = beltgrasp::app::bench::rss_kib();
    // One reference world is ~1 MiB; a leak of even 1 KiB per world would add
    // 1000 KiB here. Allow allocator noise of 2 MiB.
    assert!(after < before + 2048, "RSS grew from {before} KiB to {after} KiB over 1000 worlds");
}
