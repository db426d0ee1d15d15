"""Pass timers for a measurement build of the tet stage (issue 30).

Edits src/ in place: eprintln timers on the kernel's rounds and passes, the
restriction, the canonical order, the check and the flips' passes. Build
the bench (`cargo bench --bench tetmesh --no-run`), copy the binary, then
`git checkout src`. Never committed applied: a probe, not product code.
Each edit must find its anchor: a stale anchor stops the script.
"""

EDITS = {
    'src/tetmesh/delaunay/mod.rs': [
        ("        let mut k = Kernel::new(x);\n",
         "        let tn = std::time::Instant::now();\n        let mut k = Kernel::new(x);\n        eprintln!(\"T new {:.3}\", tn.elapsed().as_secs_f64());\n"),
        ("                done += pending.len();\n                k.sequential(&mut workers[0], &pending)?;\n                continue;",
         "                let ts = std::time::Instant::now();\n                done += pending.len();\n                k.sequential(&mut workers[0], &pending)?;\n                eprintln!(\"T round {r} seq {} {:.3}\", pending.len(), ts.elapsed().as_secs_f64());\n                continue;"),
        ("                let before = pending.len();\n                pending = k.parallel_pass(",
         "                let before = pending.len();\n                let tp = std::time::Instant::now();\n                pending = k.parallel_pass("),
        ("                let progress = before - pending.len();\n",
         "                let progress = before - pending.len();\n                eprintln!(\"T round {r} pass {pass} parts {parts} in {before} placed {progress} {:.3}\", tp.elapsed().as_secs_f64());\n"),
        ("                done += pending.len();\n                k.sequential(&mut workers[0], &pending)?;\n            }",
         "                let ts = std::time::Instant::now();\n                done += pending.len();\n                k.sequential(&mut workers[0], &pending)?;\n                eprintln!(\"T tail seq {} {:.3}\", pending.len(), ts.elapsed().as_secs_f64());\n            }"),
        ("    let kernel = Kernel::build(&nodes.x)?;\n    let inside = kernel.inside(&boundary.triangles)?;\n",
         "    let tb = std::time::Instant::now();\n    let kernel = Kernel::build(&nodes.x)?;\n    eprintln!(\"T build {:.3}\", tb.elapsed().as_secs_f64());\n    let ti = std::time::Instant::now();\n    let inside = kernel.inside(&boundary.triangles)?;\n    eprintln!(\"T inside {:.3}\", ti.elapsed().as_secs_f64());\n"),
    ],
    'src/tetmesh/mod.rs': [
        ("    canonical::canonical(&mut mesh.tets, &mut mesh.neighbours, &mesh.nodes);\n",
         "    let tc = std::time::Instant::now();\n    canonical::canonical(&mut mesh.tets, &mut mesh.neighbours, &mesh.nodes);\n    eprintln!(\"T canonical {:.3}\", tc.elapsed().as_secs_f64());\n"),
        ("    let v = validate(&mesh);\n    if !v.ok() {",
         "    let tv = std::time::Instant::now();\n    let v = validate(&mesh);\n    eprintln!(\"T check {:.3}\", tv.elapsed().as_secs_f64());\n    if !v.ok() {"),
    ],
    'src/tetmesh/flips/mod.rs': [
        ("            let (jobs, mut rest)",
         "            let t0 = std::time::Instant::now();\n            let (jobs, mut rest)"),
        ("            let per_visit = if sub < 2 { 4 } else { 10 };",
         "            let t1 = std::time::Instant::now();\n            let per_visit = if sub < 2 { 4 } else { 10 };"),
        ("            let base = Stamp::base(sub_passes);",
         "            let t2 = std::time::Instant::now();\n            let base = Stamp::base(sub_passes);"),
        ("            for (c, flipped, waits) in done {",
         "            let t3 = std::time::Instant::now();\n            for (c, flipped, waits) in done {"),
        ("            worst_first(&mut rest, &ratio);\n",
         "            worst_first(&mut rest, &ratio);\n            eprintln!(\"F sub {sub}: split {:.3} grow {:.3} visits {:.3} merge {:.3} slots {}\", (t1-t0).as_secs_f64(), (t2-t1).as_secs_f64(), (t3-t2).as_secs_f64(), t3.elapsed().as_secs_f64(), tets.len());\n"),
        ("    drop((ratio, born, failed));\n",
         "    drop((ratio, born, failed));\n    let tc = std::time::Instant::now();\n"),
        ("    drop((tets, nbr, alive));\n",
         "    drop((tets, nbr, alive));\n    eprintln!(\"F compact {:.3}\", tc.elapsed().as_secs_f64());\n"),
        ("        worst_first(&mut todo, &ratio);\n",
         "        let tw = std::time::Instant::now();\n        worst_first(&mut todo, &ratio);\n        eprintln!(\"F pass: sort {:.3} todo {}\", tw.elapsed().as_secs_f64(), todo.len());\n"),
        ("    let mut todo: Vec<u32> = (0..tets.len() as u32)",
         "    eprintln!(\"F init {:.3}\", t_init.elapsed().as_secs_f64());\n    let mut todo: Vec<u32> = (0..tets.len() as u32)"),
        ("    let x = &mesh.nodes;\n    let mut tets = std::mem::take(&mut mesh.tets);",
         "    let t_init = std::time::Instant::now();\n    let x = &mesh.nodes;\n    let mut tets = std::mem::take(&mut mesh.tets);"),
    ],
}

for path, edits in EDITS.items():
    with open(path) as f:
        s = f.read()
    for old, new in edits:
        if old not in s:
            raise SystemExit(f"{path}: anchor not found: {old!r}")
        s = s.replace(old, new, 1)
    with open(path, 'w') as f:
        f.write(s)
