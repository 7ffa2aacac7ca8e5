// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type: compressive rendering. Each chunk of frames is rendered
// sparsely by a Blender task (`cvr render --sparse-only`: one multilayer EXR
// per frame with every pass, the mask and the settings), then recovered by a
// task that depends on it (`cvr recover`, run by the same Blender with the
// Compressive Rendering extension installed on the workers).
//
// Install: copy this file into the `scripts/` folder next to the
// flamenco-manager executable and restart the Manager.

const JOB_TYPE = {
    label: "Compressive Render",
    description: "Render a fraction of each frame's pixels in Cycles, then recover the full frames",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 4, propargs: { min: 1 }, visible: "submission",
          description: "Frames per render task; each chunk gets its own recovery task" },
        { key: "fraction", type: "float", default: 0.25, propargs: { min: 0.01, max: 1.0 }, visible: "submission",
          eval: "C.scene.cvr.fraction if hasattr(C.scene, 'cvr') else 0.25",
          description: "Fraction of each frame's pixels that is rendered" },
        { key: "distribution", type: "string", default: "lps", choices: ["lps", "random", "poisson", "grid"],
          visible: "submission", description: "How the rendered pixels are chosen" },
        { key: "method", type: "string", default: "ss", choices: ["ss", "tv", "tgv", "cs-wavelet", "cs-gradient"],
          visible: "submission", description: "Recovery method" },
        { key: "backend", type: "string", default: "auto", choices: ["auto", "camera", "grid", "mask"],
          visible: "submission", description: "Sparse rendering back-end (the sparse camera needs CPU or OptiX)" },
        { key: "samples", type: "int32", default: 0, propargs: { min: 0 }, visible: "submission",
          description: "Samples per pixel (0: the scene's)" },
        { key: "addon_module", type: "string", default: "bl_ext.user_default.compressive_rendering",
          visible: "submission",
          description: "Python module of the extension on the workers (bl_ext.<repository>.compressive_rendering)" },

        // render_output_root + add_path_components determine the value of render_output_path.
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Base directory of the output; job-specific parts are appended to it" },
        { key: "add_path_components", type: "int32", required: true, default: 0, propargs: { min: 0, max: 32 },
          visible: "submission",
          description: "Number of path components of the current blend file to use in the render output path" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), last_n_dir_parts(settings.add_path_components), jobname, '{timestamp}', '######'))",
          description: "Final file path of the recovered frames (# is the frame number)" },

        { key: "blendfile", type: "string", required: true, description: "Path of the Blend file to render",
          visible: "web" },
    ],
};

function compileJob(job) {
    const settings = job.settings;
    if (!(settings.fraction > 0 && settings.fraction <= 1)) {
        throw `fraction must be in (0, 1], got ${settings.fraction}`;
    }
    const renderOutput = renderOutputPath(job);
    settings.render_output_path = renderOutput;
    const renderDir = path.dirname(renderOutput);
    const framePattern = path.basename(renderOutput);
    const sparsePattern = path.join(renderDir, "sparse", `${framePattern}.sparse.exr`);
    const outputPattern = path.join(renderDir, `${framePattern}.exr`);

    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const renderTask = author.Task(`render-${chunk}`, "blender");
        renderTask.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            args: cvrArguments(settings, ["render", "--sparse-only", "-o", sparsePattern, "--frames", chunk,
                                          "--fraction", `${settings.fraction}`,
                                          "--distribution", settings.distribution,
                                          "--method", settings.method, "--backend", settings.backend]
                                         .concat(settings.samples > 0 ? ["--samples", `${settings.samples}`] : [])),
        }));
        job.addTask(renderTask);

        const recoverTask = author.Task(`recover-${chunk}`, "blender");
        const sparseFiles = framesOf(chunk).map((frame) => framePath(sparsePattern, frame));
        recoverTask.addCommand(author.Command("exec", {
            exe: "{blender}",
            args: ["--background"].concat(cvrArguments(settings, ["recover"].concat(sparseFiles,
                                                                                    ["-o", outputPattern]))),
        }));
        recoverTask.addDependency(renderTask);
        job.addTask(recoverTask);
    }
}

// `--python-expr` runs the extension's batch entry; the arguments after `--` are cvr's.
function cvrArguments(settings, cvrArgs) {
    const expression = `from ${settings.addon_module}.cvr_addon import batch; batch.main()`;
    return ["--python-exit-code", "1", "--python-expr", expression, "--"].concat(cvrArgs);
}

// Frames of a chunk as frameChunker writes them: "5", "1-10", "3,5-7".
function framesOf(chunk) {
    const frames = [];
    for (const part of `${chunk}`.split(",")) {
        const bounds = part.trim().split("-").map((v) => parseInt(v, 10));
        const last = bounds.length > 1 ? bounds[1] : bounds[0];
        for (let frame = bounds[0]; frame <= last; frame++) frames.push(frame);
    }
    return frames;
}

// A run of # becomes the zero-padded frame number, as Blender and cvr do.
function framePath(pattern, frame) {
    return pattern.replace(/#+(?!.*#)/, (hashes) => `${frame}`.padStart(hashes.length, "0"));
}

function renderOutputPath(job) {
    const output = job.settings.render_output_path;
    if (!output) {
        throw "no render_output_path setting!";
    }
    return output.replace(/{([^}]+)}/g, (match, group0) => {
        switch (group0) {
        case "timestamp":
            return formatTimestampLocal(job.created);
        default:
            return match;
        }
    });
}
