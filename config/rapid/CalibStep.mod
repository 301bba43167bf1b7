MODULE CalibStep
    ! Pose stepping for drawstring calibration.
    !
    ! The acquisition daemon writes `target` (a jointtarget) and then increments `command`
    ! over Robot Web Services; this module copies `command` and `target` into its own
    ! variables, moves there with MoveAbsJ to a fine point, waits for standstill and reports
    ! the copied command in `done`. A command written during the move (after the daemon gave
    ! a pose up, or restarted) is therefore executed next, never reported done unexecuted.
    ! The EGM position stream runs throughout so that the daemon records full-precision
    ! joint angles at the controller's rate.
    !
    ! Set EGM_DEVICE to the name of the UDP Unicast Device that points at the daemon
    ! (Communication > UDP Unicast Device, Remote Address = the daemon's PC, Remote Port =
    ! its egm_bind port), and restart the controller after adding that device.

    CONST string EGM_DEVICE := "CALSENSOR";
    PERS jointtarget target := [[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
    PERS num command := 0;
    PERS num done := 0;
    VAR egmident egm_id;
    VAR num order := 0;
    VAR jointtarget goal;

    PROC main()
        EGMReset egm_id;
        EGMGetId egm_id;
        EGMSetupUC ROB_1, egm_id, "default", EGM_DEVICE \Joint;
        EGMStreamStart egm_id \SampleRate:=4;
        ! Start from "nothing pending" after a restart.
        done := command;
        WHILE TRUE DO
            WaitUntil command <> done \PollRate:=0.02;
            order := command;
            goal := target;
            MoveAbsJ goal, v100, fine, tool0;
            WaitRob \ZeroSpeed;
            done := order;
        ENDWHILE
    ERROR
        IF ERRNO = ERR_UDPUC_COMM THEN
            ! The stream only sends; a missing listener is not fatal for pose stepping.
            TRYNEXT;
        ENDIF
    ENDPROC
ENDMODULE
