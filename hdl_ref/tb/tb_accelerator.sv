// Test bench of the accelerator (design.md section 5): loads an image and a weight
// stream from files, plays the microcontroller side of the link at the configured rate, runs
// one whole inference, writes every layer's output and the per-layer cycle counts to files,
// compares them with expected files and ends with one line: `PASS: ...` or `FAIL: ...`.
//
// Plusargs (all files one hex byte per line, planes after planes):
//   +image=FILE       3 x H x W bytes (R, G, B planes)
//   +weights=FILE     43 x 112 bytes (the record stream in schedule order, design.md section 4)
//   +expect=DIR       DIR/layer<i>.hex for i = 0..8 and DIR/cycles.txt ("<cycles> <stall>"
//                     per layer, then the total)
//   +out=DIR          writes DIR/layer<i>.hex, DIR/cycles.txt ("<i> <cycles> <stall> <passes>"
//                     per layer, then "total <cycles>") and DIR/result.hex (the logit plane
//                     read back through the result port)
//   +byte_cycles=N    FPGA cycles per link slot (default 37: 740 ns at 50 MHz)
//   +header_slots=N   command slots before a record's data bytes (default 1)
//   +camera=N         camera bank the frame is written to and conv1 reads (default 0)
//   +max_cycles=N     give up after N inference cycles (default 10,000,000)
//
// The MCU model: after the FPGA's request (`link_req`, the first cycle of a record's first
// slot) it sends header_slots command slots (the record index) and then the record's 112
// bytes, each slot byte_cycles cycles long with `link_stb` in its last cycle; that strobe is
// the MCU's byte strobe as seen after the FPGA's synchroniser.

module tb_accelerator #(
    parameter W = 88,
    parameter H = 72
) (
    input wire clk
);
    localparam N = W * H;
    localparam AW = $clog2(N);
    localparam RECORDS = 43;
    localparam RECORD_BYTES = 112;
    localparam LAYERS = 9;

    string image_file, weights_file, expect_dir, out_dir, failure;
    integer byte_cycles, header_slots, camera, max_cycles;

    reg [7:0] image [0:3*N-1];
    reg [7:0] stream [0:RECORDS*RECORD_BYTES-1];
    reg [7:0] dumped [0:12*N-1];
    reg [7:0] logits [0:N-1];

    // ---- Design under test --------------------------------------------------------------------
    reg rst = 1'b1, start = 1'b0, cam_we = 1'b0, res_en = 1'b0;
    reg [AW-1:0] cam_addr = 0, res_addr = 0;
    reg [23:0] cam_rgb = 0;
    wire running, done, stall, swap, pass_done, layer_done, shadow_full;
    wire [3:0] step, pass;
    wire link_req, link_stb, link_busy;
    wire [7:0] link_data, res_logit;

    accelerator #(.W(W), .H(H)) dut (
        .clk(clk),
        .rst(rst),
        .start(start),
        .camera(camera[2:0]),
        .running(running),
        .done(done),
        .step(step),
        .pass(pass),
        .stall(stall),
        .swap(swap),
        .pass_done(pass_done),
        .layer_done(layer_done),
        .shadow_full(shadow_full),
        .cam_we(cam_we),
        .cam_bank(camera[2:0]),
        .cam_addr(cam_addr),
        .cam_rgb(cam_rgb),
        .header_slots(header_slots[7:0]),
        .link_req(link_req),
        .link_stb(link_stb),
        .link_data(link_data),
        .link_busy(link_busy),
        .res_en(res_en),
        .res_addr(res_addr),
        .res_logit(res_logit)
    );

    // ---- The microcontroller ------------------------------------------------------------------
    reg mcu_busy = 1'b0;
    integer mcu_left = 0, mcu_slot = 0, mcu_rec = 0;
    wire mcu_active = mcu_busy || link_req;
    wire [31:0] left_now = mcu_busy ? mcu_left : byte_cycles;
    wire [31:0] slot_now = mcu_busy ? mcu_slot : 0;
    assign link_stb = mcu_active && left_now == 1;
    assign link_data = slot_now < header_slots ? mcu_rec[7:0]
                     : stream[mcu_rec * RECORD_BYTES + slot_now - header_slots];

    always @(posedge clk) begin
        if (!running) begin
            mcu_busy <= 1'b0;
            mcu_rec <= 0;
        end else if (mcu_active) begin
            if (left_now == 1) begin
                if (slot_now + 1 == header_slots + RECORD_BYTES) begin
                    mcu_busy <= 1'b0;
                    mcu_rec <= mcu_rec + 1;
                end else begin
                    mcu_busy <= 1'b1;
                    mcu_slot <= slot_now + 1;
                    mcu_left <= byte_cycles;
                end
            end else begin
                mcu_busy <= 1'b1;
                mcu_slot <= slot_now;
                mcu_left <= left_now - 1;
            end
        end
    end

    // ---- Reading a working bank's planes (the outputs are snapshots of the banks) -------------
    `define PEEK_PLANE(P) P: peek = work ? dut.g_bank[6].u_bank.g_plane[P].u_plane.mem[a] \
                                         : dut.g_bank[5].u_bank.g_plane[P].u_plane.mem[a];
    function [7:0] peek(input integer work, input integer p, input integer a);
        case (p)
            `PEEK_PLANE(0) `PEEK_PLANE(1) `PEEK_PLANE(2) `PEEK_PLANE(3)
            `PEEK_PLANE(4) `PEEK_PLANE(5) `PEEK_PLANE(6) `PEEK_PLANE(7)
            `PEEK_PLANE(8) `PEEK_PLANE(9) `PEEK_PLANE(10) `PEEK_PLANE(11)
            default: peek = 8'd0;
        endcase
    endfunction

    // Output planes and plane size of layer l (design.md section 2, at H x W).
    function integer out_planes(input integer l);
        out_planes = l == 7 ? 6 : l == 8 ? 1 : 12;
    endfunction
    function integer out_pixels(input integer l);
        case (l)
            2, 5: out_pixels = N / 4;
            3, 4: out_pixels = N / 16;
            default: out_pixels = N;
        endcase
    endfunction

    task automatic fail_once(input string msg);
        if (failure == "") failure = msg;
    endtask

    // Read a file of hex bytes into `buffer` (at most `max`); returns how many were read, or -1
    // when the file cannot be opened.
    reg [7:0] buffer [];
    function automatic integer read_hex(input string path, input integer max);
        integer fd, n, v, r;
        buffer = new[max];
        fd = $fopen(path, "r");
        n = -1;
        if (fd != 0) begin
            n = 0;
            r = $fscanf(fd, "%h\n", v);
            while (r == 1 && n < max) begin
                buffer[n] = v[7:0];
                n = n + 1;
                r = $fscanf(fd, "%h\n", v);
            end
            $fclose(fd);
        end
        read_hex = n;
    endfunction

    // Dump layer l from its bank into out/layer<l>.hex and compare with expect/layer<l>.hex.
    task automatic dump_layer(input integer l);
        integer fd, p, a, n, planes, count, expected, bad;
        planes = out_planes(l);
        n = out_pixels(l);
        count = planes * n;
        fd = $fopen($sformatf("%s/layer%0d.hex", out_dir, l), "w");
        for (p = 0; p < planes; p = p + 1) begin
            for (a = 0; a < n; a = a + 1) begin
                dumped[p * n + a] = peek(l % 2, p, a);
                $fwrite(fd, "%02x\n", dumped[p * n + a]);
            end
        end
        $fclose(fd);
        expected = read_hex($sformatf("%s/layer%0d.hex", expect_dir, l), count);
        if (expected != count) begin
            fail_once($sformatf("%s/layer%0d.hex has %0d bytes, layer %0d has %0d",
                                expect_dir, l, expected, l, count));
        end else begin
            bad = -1;
            for (a = 0; a < count && bad < 0; a = a + 1) begin
                if (dumped[a] != buffer[a]) bad = a;
            end
            if (bad >= 0) begin
                fail_once($sformatf("layer %0d plane %0d pixel %0d: rtl %02x, expected %02x",
                                    l, bad / n, bad % n, dumped[bad], buffer[bad]));
            end
        end
    endtask

    // ---- Sequencing ---------------------------------------------------------------------------
    localparam P_RESET = 0, P_LOAD = 1, P_START = 2, P_RUN = 3, P_READ = 4, P_CHECK = 5;
    integer phase = P_RESET, count = 0, cyc = 0, layer_start = 0, total = 0;
    integer cycles [0:LAYERS-1];
    integer stalls [0:LAYERS-1];
    integer passes [0:LAYERS-1];
    integer dump_pending = -1;

    initial begin
        integer n;
        failure = "";
        if (!$value$plusargs("image=%s", image_file)) begin
            $display("FAIL: missing +image=FILE");
            $finish;
        end
        if (!$value$plusargs("weights=%s", weights_file)) begin
            $display("FAIL: missing +weights=FILE");
            $finish;
        end
        if (!$value$plusargs("expect=%s", expect_dir)) begin
            $display("FAIL: missing +expect=DIR");
            $finish;
        end
        if (!$value$plusargs("out=%s", out_dir)) begin
            $display("FAIL: missing +out=DIR");
            $finish;
        end
        if (!$value$plusargs("byte_cycles=%d", byte_cycles)) byte_cycles = 37;
        if (!$value$plusargs("header_slots=%d", header_slots)) header_slots = 1;
        if (!$value$plusargs("camera=%d", camera)) camera = 0;
        if (!$value$plusargs("max_cycles=%d", max_cycles)) max_cycles = 10000000;
        if (byte_cycles < 1 || header_slots < 0 || header_slots > 255 || camera < 0 || camera > 4) begin
            $display("FAIL: +byte_cycles=%0d +header_slots=%0d +camera=%0d out of range",
                     byte_cycles, header_slots, camera);
            $finish;
        end
        n = read_hex(image_file, 3 * N);
        for (integer i = 0; i < n; i = i + 1) image[i] = buffer[i];
        if (n != 3 * N) begin
            $display("FAIL: %s: %0d image bytes, expected %0d (3 x %0d x %0d)", image_file, n, 3 * N, H, W);
            $finish;
        end
        n = read_hex(weights_file, RECORDS * RECORD_BYTES);
        for (integer i = 0; i < n; i = i + 1) stream[i] = buffer[i];
        if (n != RECORDS * RECORD_BYTES) begin
            $display("FAIL: %s: %0d stream bytes, expected %0d (43 records of 112)", weights_file, n,
                     RECORDS * RECORD_BYTES);
            $finish;
        end
        for (n = 0; n < LAYERS; n = n + 1) begin
            stalls[n] = 0;
            passes[n] = 0;
        end
    end

    always @(posedge clk) begin
        case (phase)
            P_RESET: begin
                count <= count + 1;
                if (count == 3) begin
                    rst <= 1'b0;
                    phase <= P_LOAD;
                    count <= 0;
                end
            end
            P_LOAD: begin
                // The camera interface: one RGB pixel per cycle.
                cam_we <= count < N;
                cam_addr <= count[AW-1:0];
                cam_rgb <= count < N ? {image[2 * N + count], image[N + count], image[count]} : 24'd0;
                count <= count + 1;
                if (count == N) phase <= P_START;
            end
            P_START: begin
                cam_we <= 1'b0;
                start <= 1'b1;
                phase <= P_RUN;
            end
            P_RUN: begin
                start <= 1'b0;
                if (dump_pending >= 0) begin
                    dump_layer(dump_pending);
                    dump_pending <= -1;
                end
                if (running) begin
                    stalls[step] <= stalls[step] + stall;
                    passes[step] <= passes[step] + swap;
                    if (stall && !link_busy && !link_req) begin
                        fail_once($sformatf("cycle %0d: layer %0d waits for a record but the link has no more", cyc, step));
                        phase <= P_CHECK;
                    end
                    if (layer_done) begin
                        cycles[step] <= cyc + 1 - layer_start;
                        layer_start <= cyc + 1;
                        dump_pending <= step;
                    end
                    cyc <= cyc + 1;
                    if (cyc + 1 >= max_cycles) begin
                        fail_once($sformatf("no end after %0d cycles", max_cycles));
                        phase <= P_CHECK;
                    end
                end else if (done && dump_pending < 0 && cyc > 0) begin
                    total <= cyc;
                    phase <= P_READ;
                    count <= 0;
                    res_en <= 1'b1;
                    res_addr <= 0;
                end
            end
            P_READ: begin
                // The result port: address in one cycle, logit on res_logit in the next.
                if (count >= 1) logits[count - 1] <= res_logit;
                count <= count + 1;
                res_addr <= res_addr + 1'b1;
                res_en <= count + 1 < N;
                if (count == N) phase <= P_CHECK;
            end
            P_CHECK: begin
                conclude();
            end
            default: ;
        endcase
    end

    task automatic conclude();
        integer fd, l, a, ec, es, r, et;
        fd = $fopen($sformatf("%s/cycles.txt", out_dir), "w");
        for (l = 0; l < LAYERS; l = l + 1) begin
            $fwrite(fd, "%0d %0d %0d %0d\n", l, cycles[l], stalls[l], passes[l]);
        end
        $fwrite(fd, "total %0d\n", total);
        $fclose(fd);
        fd = $fopen($sformatf("%s/result.hex", out_dir), "w");
        for (a = 0; a < N; a = a + 1) $fwrite(fd, "%02x\n", logits[a]);
        $fclose(fd);
        for (a = 0; a < N && failure == ""; a = a + 1) begin
            if (logits[a] != dumped[a]) begin
                fail_once($sformatf("result port pixel %0d: %02x, the bank holds %02x", a, logits[a], dumped[a]));
            end
        end
        fd = $fopen($sformatf("%s/cycles.txt", expect_dir), "r");
        if (fd == 0) begin
            fail_once($sformatf("cannot open %s/cycles.txt", expect_dir));
        end else begin
            for (l = 0; l < LAYERS; l = l + 1) begin
                r = $fscanf(fd, "%d %d\n", ec, es);
                if (r != 2) begin
                    fail_once($sformatf("%s/cycles.txt: line %0d is not '<cycles> <stall>'", expect_dir, l + 1));
                end else if (ec != cycles[l] || es != stalls[l]) begin
                    fail_once($sformatf("layer %0d: rtl %0d cycles (%0d stall), expected %0d (%0d stall)",
                                        l, cycles[l], stalls[l], ec, es));
                end
            end
            r = $fscanf(fd, "%d\n", et);
            if (r != 1) fail_once($sformatf("%s/cycles.txt: no total", expect_dir));
            else if (et != total) fail_once($sformatf("rtl %0d cycles in all, expected %0d", total, et));
            $fclose(fd);
        end
        if (failure == "") begin
            $display("PASS: %0d layers bit-exact, per-layer cycles equal, %0d cycles", LAYERS, total);
        end else begin
            $display("FAIL: %s", failure);
        end
        $finish;
    endtask
endmodule
